"""A notebook session with umevo's Python client, as a script.

    umevo serve &                                # in another terminal; writes ./data/api-token
    python examples/client.py [SERVER_URL]       # default: UMEVO_SERVER or 127.0.0.1:8000

The token is UMEVO_API_TOKEN, else the token file of ./data (see README "From Python").
Rerunning it submits nothing new: the idempotency key maps to the experiment of the first run.
"""

from __future__ import annotations

import sys
from typing import Any

from server.client import Client, ClientError, MissingDependency

SPEC: dict[str, Any] = {
    "name": "client-example",
    "seed": 11,
    "organiser": {"behaviours": ["B1.1", "B2.1", "B3.1", "B4.1"], "degree": 1},
    "evaluation": {"copies": 2, "steps": 200, "battery_life_s": 2.0},
    "ga": {"population_size": 8, "generations": 4},
}


def main(server: str | None = None) -> dict[str, Any]:
    with Client(server) as client:
        experiment = client.submit(SPEC, idempotency_key="examples/client.py v1")
        print(f"submitted {experiment['id']} ({experiment['status']})")

        done = client.wait(experiment["id"], progress=True, timeout=600, poll_interval=0.5)
        print(f"{done['id']} {done['status']} after {done['current_generation']} generations")

        history = client.history(done["id"])  # numpy arrays, one element per generation
        for g, best, mean in zip(history.generation, history.best, history.mean, strict=True):
            print(f"generation {g}: best {best:.3f}, mean {mean:.3f}")

        try:
            frame = client.generations_frame(done["id"])
            print(f"DataFrame: {len(frame)} rows, columns {', '.join(frame.columns[:6])}, ...")
        except MissingDependency as exc:  # pandas is optional
            print(f"no DataFrame: {exc}")

        organiser = client.best_organiser(done["id"])
        assert organiser is not None  # a completed experiment has a best individual
        print(organiser)

        trace = client.replay(done["id"], stride=20)
        print(
            f"replay of generation {trace['generation']}, individual {trace['individual']}: "
            f"fitness {trace['fitness']:.3f}, reproduces the stored one: "
            f"{trace['reproduces_stored_fitness']}"
        )
        return {"experiment": done, "history": history, "organiser": organiser, "trace": trace}


if __name__ == "__main__":
    try:
        main(sys.argv[1] if len(sys.argv) > 1 else None)
    except ClientError as exc:  # refused, unreachable, failed: the message says what to do
        sys.exit(f"examples/client.py: {exc}")
