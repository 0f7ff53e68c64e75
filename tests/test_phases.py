"""Fill once, open many, from Python: ``Silo.fill`` writes the settled state, ``Silo.run(settled=)``
opens it, bit for bit like a single run; a scene filled otherwise is refused with the field named."""

from __future__ import annotations

import pyarrow.compute as pc
import pytest


def test_fill_then_run_from_matches_a_single_run(micro_silo, micro_run, tmp_path):
    settled = micro_silo.fill(out=tmp_path / "settled")
    assert settled.complete
    rep = settled.report
    assert rep["column_top_m"] > 0 and 0 < rep["max_overlap_over_radius"] < 0.2
    t = settled.particles()
    assert t.num_rows == 500
    assert pc.min(t["time"]).as_py() == pytest.approx(micro_run.summary.t_open_s, abs=0)
    run = micro_silo.run(out=tmp_path / "opened", settled=settled)
    assert run.complete
    assert run.crossings().equals(micro_run.crossings())
    assert run.results == micro_run.results
    assert run.summary.opened_from == str(tmp_path / "settled")
    # Another outlet opens the same settled state.
    wider = micro_silo.replace({"outlet.radius": 0.07, "discharge.duration": 0.2})
    assert wider.run(out=tmp_path / "wider", settled=settled).complete


def test_a_differently_filled_scene_is_refused(micro_silo, tmp_path):
    settled = micro_silo.fill(out=tmp_path / "settled")
    other = micro_silo.replace({"material.friction": 0.4})
    with pytest.raises(ValueError, match=r"material\.friction = 0\.4 in the scene, 0\.5 in the settled state"):
        other.run(out=tmp_path / "bad", settled=settled)


def test_run_json_says_which_rule_ended_each_phase(micro_run):
    phases = micro_run.summary.phases
    # The micro silo's windows (0.1 s and 0.4 s) are shorter than the steadiness test's ten
    # intervals and the 20 snapshots of the SE target, so it asks for fixed windows.
    assert phases.transient_ended_by == "fixed window: discharge.transient = 0.1 s"
    assert phases.sampling_ended_by == "fixed window: discharge.duration = 0.4 s"
    # Its steadiness flags: no transient flag (fixed windows ask for no test); the window's own
    # slope and halves tests on its 4 intervals of 0.1 s; the whole series (5 intervals) is
    # shorter than the test's 10, so it is not assessed.
    st = micro_run.summary.steadiness
    assert st is not None and st.window is not None and st.window.slope_z is not None
    assert st.z == 2.0 and st.min_intervals == 10 and st.fixed_windows is True
    assert st.transient_at_bound is False and "transient_at_bound" not in st.flags
    assert st.window.intervals == 4
    assert st.series_steady is None
    assert set(st.flags) <= {"window_slope", "window_halves"}
    assert st.flagged == bool(st.flags)
    assert ("window_slope" in st.flags) == (st.window.slope_z > 2.0)
    assert [s.stage for s in phases.fill_stages] == [0]
