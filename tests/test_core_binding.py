"""The extension module loads and agrees with the paper scene's contact numbers (docs/physics.md)."""

import math

import pytest

import siloflow


def test_version_is_exposed():
    assert siloflow.__version__.count(".") == 2


def test_paper_contact_time_matches_spec():
    # docs/physics.md, the paper scene: particle–particle gamma_n ≈ 164.3 kg/s, t_c ≈ 7.70e-5 s.
    m = 7520.0 * 4.0 / 3.0 * math.pi * (1 / 64) ** 3
    gamma, tc = siloflow.contact_time(1e8, 0.9, m / 2)
    assert gamma == pytest.approx(164.3, abs=0.05)
    assert tc == pytest.approx(7.70e-5, abs=5e-8)


def test_bad_input_raises_value_error_naming_the_field():
    with pytest.raises(ValueError, match="material.restitution = 1.5"):
        siloflow.contact_time(1e8, 1.5, 0.06)
