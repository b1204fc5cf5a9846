"""scripts/typecheck.py's rule: a file over its baseline count fails, one under it is reported."""

import importlib.util
import json
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _script():
    spec = importlib.util.spec_from_file_location("typecheck", ROOT / "scripts" / "typecheck.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_more_errors_in_a_file_fail_and_fewer_are_reported():
    compare = _script().compare
    worse, better = compare(Counter({"a.py": 3, "b.py": 1, "new.py": 2}), {"a.py": 3, "b.py": 2, "gone.py": 4})
    assert worse == {"new.py": (2, 0)}
    assert better == {"b.py": (1, 2), "gone.py": (0, 4)}
    assert compare(Counter({"a.py": 4}), {"a.py": 3}) == ({"a.py": (4, 3)}, {})


def test_the_baseline_names_package_files_that_exist():
    baseline = json.loads((ROOT / "scripts" / "typecheck_baseline.json").read_text())
    assert baseline and all(n > 0 for n in baseline.values())
    missing = [f for f in baseline if not (ROOT / f).is_file() or not f.startswith("npst_robot/")]
    assert not missing, missing
