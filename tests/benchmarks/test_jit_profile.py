"""benchmarks/jit_profile.py names numba's mangled functions as module.function."""

from __future__ import annotations

from benchmarks.jit_profile import _short


def test_a_mangled_numba_name_reads_as_its_module_and_function() -> None:
    assert _short("_ZN4core3sim8sensors211sense_arenaB4v116B54c8tJTIeFIjx") == (
        "sensors2.sense_arena"
    )
    assert _short("cfunc._ZN4core10evaluation8rollout210rollout_v2B3v55") == ("rollout2.rollout_v2")


def test_a_name_that_is_not_mangled_is_kept_as_it_is() -> None:
    assert _short("NRT_incref") == "NRT_incref"
