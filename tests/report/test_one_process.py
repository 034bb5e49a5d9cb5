"""A report's stages give the same output in one process, after other work, as in a fresh process.

The engines keep compiled forms per setting, keyed by content (``provesafe.setting``), never by object identity,
so what ran before a stage in the same process cannot change its result.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from provesafe.catalog import get_protocol
from provesafe.params import load_params
from provesafe.report.settings import Settings
from provesafe.report.stages import run_stage

ROOT = Path(__file__).resolve().parents[2]
FIXTURE = ROOT / "tests" / "fixtures" / "variants" / "hunt-broken-no-quadratic.toml"
SETTINGS = Settings(seed=3, hunt_examples=6, stages=("hunt",), workers=1)

CHILD = """
import json, sys
from pathlib import Path
from provesafe.catalog import get_protocol
from provesafe.params import load_params
from provesafe.report.settings import Settings
from provesafe.report.stages import run_stage
out = run_stage("hunt", get_protocol("lmk"), load_params("paper"), None,
                Settings(seed=3, hunt_examples=6, stages=("hunt",), workers=1), Path(sys.argv[1]))
print(json.dumps([r.to_dict() for r in out.rows]))
"""


def _rows(outcome: object) -> list[dict[str, object]]:
    return [r.to_dict() for r in outcome.rows]  # type: ignore[attr-defined]


HUNT_CODE = """
import json, sys
from provesafe.catalog import get_protocol
from provesafe.hunt import hunt
from provesafe.params import load_params


def summary(out_dir):
    res = hunt(get_protocol("lmk"), load_params("paper"), properties=["collision", "min-gap"], max_examples=6,
               seed=3, out_dir=out_dir, scenario_kinds=["pair", "hv-follower"], replay_known=False, plot=False)
    out = {}
    for name, ph in res.properties.items():
        d = ph.to_dict()
        for k in ("seconds", "first_hit_seconds", "file"):
            d.pop(k)
        out[name] = d
    return json.loads(json.dumps(out, sort_keys=True, default=str))
"""


def test_hunt_in_one_process_equals_a_fresh_process(tmp_path: Path) -> None:
    """A single-lane hunt after a hunt of another protocol and a short simulation, in this process, gives what the
    same hunt gives in a fresh interpreter (no cache keyed by object identity or by what ran before)."""
    from provesafe.hunt import hunt
    from provesafe.sim import run, scenarios

    params = load_params("paper")
    hunt(get_protocol(str(FIXTURE)), params, properties=["collision"], max_examples=4, seed=3,
         out_dir=tmp_path / "other", scenario_kinds=["pair"], replay_known=False, plot=False)
    run(scenarios.two_vehicle(steps=50), get_protocol("lmk"), params, None)
    ns: dict[str, object] = {}
    exec(compile(HUNT_CODE, "<hunt-code>", "exec"), ns)  # the child's program, run here too
    here = ns["summary"](str(tmp_path / "here"))  # type: ignore[operator]
    child = subprocess.run([sys.executable, "-c", HUNT_CODE + "\nprint(json.dumps(summary(sys.argv[1])))\n",
                            str(tmp_path / "fresh")], capture_output=True, text=True, timeout=600,
                           env=dict(os.environ, PYTHONPATH=str(ROOT)), check=True)
    assert json.loads(child.stdout.strip().splitlines()[-1]) == here


@pytest.mark.slow
def test_hunt_stage_in_one_process_equals_a_fresh_process(tmp_path: Path) -> None:
    """The hunt stage after a hunt of another protocol and a short simulation, in this process, gives the rows
    the same stage gives in a fresh interpreter."""
    from provesafe.sim import run, scenarios

    params = load_params("paper")
    run_stage("hunt", get_protocol(str(FIXTURE)), params, None, SETTINGS, tmp_path / "other")
    run(scenarios.two_vehicle(steps=50), get_protocol("lmk"), params, None)  # a short simulation
    here = _rows(run_stage("hunt", get_protocol("lmk"), params, None, SETTINGS, tmp_path / "here"))
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    child = subprocess.run([sys.executable, "-c", CHILD, str(tmp_path / "fresh")], capture_output=True, text=True,
                           timeout=600, env=env, check=True)
    fresh = json.loads(child.stdout.strip().splitlines()[-1])
    assert fresh == here
