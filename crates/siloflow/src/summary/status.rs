//! How a run or a fill ended: [`RunStatus`], with the sentence that names it for people.
//!
//! `run.json` and `fill.json` of format 2 write the status as one word (`"finished"`, …) and the
//! particulars in `status_detail`. Format 1 wrote one sentence (`"clogged: no sphere left …"`);
//! [`RunStatus::from_sentence`] reads it back.

use serde::{Deserialize, Serialize};

/// How a run or a fill ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RunStatus {
    /// A discharge reached the end of its sampling window (`run.json`).
    Finished,
    /// A fill settled (`fill.json`).
    Settled,
    /// Stopped at `--until`, with a checkpoint; `--resume` continues it.
    StoppedEarly,
    /// Stopped by an interrupt (Ctrl-C, SIGTERM), with a checkpoint; `--resume` continues it.
    Interrupted,
    /// The outlet clogged; the detail says when. The run is complete.
    Clogged,
    /// Stopped by the run-time guard or an engine failure; the detail says why.
    Stopped,
}

const STOPPED_EARLY: &str = "stopped early (--until)";
const STOPPED: &str = "stopped by the guard";

impl RunStatus {
    /// The word `run.json` writes.
    pub fn as_str(self) -> &'static str {
        match self {
            RunStatus::Finished => "finished",
            RunStatus::Settled => "settled",
            RunStatus::StoppedEarly => "stopped_early",
            RunStatus::Interrupted => "interrupted",
            RunStatus::Clogged => "clogged",
            RunStatus::Stopped => "stopped",
        }
    }

    /// The status as one sentence for people, with its detail: what format 1 wrote as
    /// `status` ("finished", "clogged: no sphere left …", "stopped by the guard: …").
    pub fn sentence(self, detail: Option<&str>) -> String {
        let head = match self {
            RunStatus::StoppedEarly => STOPPED_EARLY,
            RunStatus::Stopped => STOPPED,
            s => s.as_str(),
        };
        let sep = if self == RunStatus::StoppedEarly {
            ";"
        } else {
            ":"
        };
        match detail {
            Some(d) if !d.is_empty() => format!("{head}{sep} {d}"),
            _ => head.to_string(),
        }
    }

    /// A format-1 sentence read back as the status and its detail; None for a sentence no
    /// siloflow wrote.
    pub fn from_sentence(s: &str) -> Option<(RunStatus, Option<String>)> {
        let split = |head: &str| -> Option<Option<String>> {
            let rest = s.strip_prefix(head)?;
            if rest.is_empty() {
                return Some(None);
            }
            let rest = rest.strip_prefix(':').or_else(|| rest.strip_prefix(';'))?;
            Some(Some(rest.trim().to_string()))
        };
        for (head, status) in [
            ("finished", RunStatus::Finished),
            ("settled", RunStatus::Settled),
            (STOPPED_EARLY, RunStatus::StoppedEarly),
            ("interrupted", RunStatus::Interrupted),
            ("clogged", RunStatus::Clogged),
            (STOPPED, RunStatus::Stopped),
        ] {
            if let Some(detail) = split(head) {
                return Some((status, detail));
            }
        }
        None
    }

    /// Whether `--resume` continues the run from its checkpoint.
    pub fn resumable(self) -> bool {
        matches!(self, RunStatus::StoppedEarly | RunStatus::Interrupted)
    }
}

/// A status with its particulars: what ended a run, before its summary is written.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Outcome {
    pub status: RunStatus,
    pub detail: Option<String>,
}

impl Outcome {
    pub fn new(status: RunStatus, detail: Option<String>) -> Self {
        Outcome { status, detail }
    }

    /// The sentence of [`RunStatus::sentence`].
    pub fn sentence(&self) -> String {
        self.status.sentence(self.detail.as_deref())
    }

    /// A sentence read back ([`RunStatus::from_sentence`]).
    pub fn from_sentence(s: &str) -> Option<Self> {
        RunStatus::from_sentence(s).map(|(status, detail)| Outcome { status, detail })
    }
}

impl std::fmt::Display for RunStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every sentence a format-1 file holds reads back as its status and detail, and the
    /// sentence of a status is the format-1 sentence again.
    #[test]
    fn format_1_sentences_read_back() {
        let cases = [
            ("finished", RunStatus::Finished, None),
            ("settled", RunStatus::Settled, None),
            ("interrupted", RunStatus::Interrupted, None),
            (
                "stopped early (--until); continue with --resume",
                RunStatus::StoppedEarly,
                Some("continue with --resume"),
            ),
            (
                "clogged: no sphere left through the outlet between t = 1.000 s and t = 2.100 s",
                RunStatus::Clogged,
                Some("no sphere left through the outlet between t = 1.000 s and t = 2.100 s"),
            ),
            (
                "stopped by the guard: overlap 0.3 > 0.2",
                RunStatus::Stopped,
                Some("overlap 0.3 > 0.2"),
            ),
        ];
        for (sentence, status, detail) in cases {
            let (s, d) = RunStatus::from_sentence(sentence).unwrap();
            assert_eq!((s, d.as_deref()), (status, detail), "{sentence}");
            assert_eq!(s.sentence(d.as_deref()), sentence);
        }
        assert_eq!(RunStatus::from_sentence("finishedness"), None);
        assert_eq!(RunStatus::from_sentence("something else"), None);
    }

    #[test]
    fn the_wire_word_is_the_display_word() {
        for s in [
            RunStatus::Finished,
            RunStatus::Settled,
            RunStatus::StoppedEarly,
            RunStatus::Interrupted,
            RunStatus::Clogged,
            RunStatus::Stopped,
        ] {
            assert_eq!(serde_json::to_value(s).unwrap(), s.as_str());
            assert_eq!(s.to_string(), s.as_str());
        }
    }
}
