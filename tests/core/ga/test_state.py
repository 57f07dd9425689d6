"""GAState: immutability, invariants, bit-exact serialisation and resumption."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from core.ga import STATE_FORMAT, GAConfig, GAState, StopReason, ask, initial_state, tell

REPO_ROOT = Path(__file__).resolve().parents[3]


def evolved_state(generations: int = 3, seed: int = 17) -> tuple[GAConfig, GAState]:
    config = GAConfig(population_size=12, generations=50)
    state = initial_state(config, 5, seed)
    for _ in range(generations):
        population = ask(config, state)
        state = tell(config, state, population, -np.sum(population**2, axis=1))
    return config, state


def test_state_round_trip_is_bit_exact():
    _, state = evolved_state()
    # Values that a decimal encoding would damage: signed zero, subnormals, many digits.
    parents = state.parents.copy()
    parents[0, :3] = [-0.0, 5e-324, 0.1 + 0.2]
    state = GAState(**{**state.__dict__, "parents": parents})
    data = json.loads(json.dumps(state.to_dict()))
    restored = GAState.from_dict(data)
    assert restored == state
    for name in ("parents", "parent_fitness", "best_chromosome"):
        assert getattr(restored, name).tobytes() == getattr(state, name).tobytes()
    assert np.signbit(restored.parents[0, 0])
    assert restored.to_dict() == state.to_dict()
    assert data["format"] == STATE_FORMAT


def test_fresh_and_stopped_states_round_trip():
    fresh = initial_state(GAConfig(), 4, seed=0)
    assert GAState.from_dict(json.loads(json.dumps(fresh.to_dict()))) == fresh
    config = GAConfig(population_size=4, generations=1)
    stopped = tell(config, fresh, ask(config, fresh), np.zeros(4))
    restored = GAState.from_dict(json.loads(json.dumps(stopped.to_dict())))
    assert restored == stopped and restored.stop_reason is StopReason.GENERATIONS


def test_resume_from_serialised_state_asks_same_population():
    config, state = evolved_state()
    restored = GAState.from_dict(json.loads(json.dumps(state.to_dict())))
    assert np.array_equal(ask(config, restored), ask(config, state))
    # Both runs keep agreeing generation after generation.
    for _ in range(3):
        a, b = ask(config, state), ask(config, restored)
        assert a.tobytes() == b.tobytes()
        state = tell(config, state, a, -np.sum(a**2, axis=1))
        restored = tell(config, restored, b, -np.sum(b**2, axis=1))
    assert restored == state


def test_resume_in_another_process_asks_same_population(tmp_path):
    config, state = evolved_state()
    (tmp_path / "state.json").write_text(json.dumps(state.to_dict()))
    script = (
        "import json, sys\n"
        "from core.ga import GAConfig, GAState, ask\n"
        "state = GAState.from_dict(json.load(open(sys.argv[1])))\n"
        "config = GAConfig.model_validate_json(sys.argv[2])\n"
        "sys.stdout.write(ask(config, state).tobytes().hex())\n"
    )
    env = {**os.environ, "PYTHONPATH": str(REPO_ROOT), "PYTHONHASHSEED": "99"}
    result = subprocess.run(
        [sys.executable, "-c", script, str(tmp_path / "state.json"), config.model_dump_json()],
        capture_output=True,
        text=True,
        check=True,
        env=env,
        cwd=REPO_ROOT,
    )
    assert bytes.fromhex(result.stdout) == ask(config, state).tobytes()


def test_state_arrays_are_read_only_copies():
    _, state = evolved_state(1)
    with pytest.raises(ValueError, match="read-only"):
        state.parents[0, 0] = 1.0
    with pytest.raises(AttributeError):
        state.generation = 5  # type: ignore[misc]


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"format": "umevo.ga.state/0"}, "incompatible version"),
        ({"seed": -1}, "seed=-1"),
        ({"generation": 1.5}, "must be an integer"),
        ({"stop_reason": "bored"}, "stop_reason='bored'"),
        ({"stopped": True}, "stopped must be True exactly when"),
        ({"best_fitness": None}, "go together"),
        ({"unexpected": 1}, "unexpected \\['unexpected'\\]"),
    ],
)
def test_from_dict_rejects_malformed_state(change, match):
    _, state = evolved_state(1)
    with pytest.raises(ValueError, match=match):
        GAState.from_dict({**state.to_dict(), **change})


def test_from_dict_rejects_corrupt_arrays():
    _, state = evolved_state(1)
    data = state.to_dict()
    short = {**data["parents"], "shape": [12, 6]}
    with pytest.raises(ValueError, match="bytes, not 8 per entry"):
        GAState.from_dict({**data, "parents": short})
    with pytest.raises(ValueError, match="not valid base64"):
        GAState.from_dict({**data, "parents": {**data["parents"], "data": "***"}})
    wrong_genes = {**data["best_chromosome"], "shape": [1, 5]}
    with pytest.raises(ValueError, match="best_chromosome has shape"):
        GAState.from_dict({**data, "best_chromosome": wrong_genes})
