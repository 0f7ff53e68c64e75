//! Command-line helpers shared by the benchmarks.

/// A comma-separated thread list ("1,2,4"), each entry at least 1.
pub fn thread_list(arg: Option<String>) -> Vec<usize> {
    let arg = arg.expect("--threads needs a list such as 1,2,4");
    arg.split(',')
        .map(|t| match t.trim().parse::<usize>() {
            Ok(n) if n >= 1 => n,
            _ => panic!("invalid --threads entry {t:?}: allowed integers >= 1, e.g. 1,2,4"),
        })
        .collect()
}
