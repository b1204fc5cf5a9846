#!/usr/bin/env bash
# Build the wheel, install it into a fresh venv, and use it from an empty folder as a user would:
# the README's headline command, `demos validate`, `env paths`, the headline on --backend mujoco
# with the mujoco extra, and the TUI starting headless.
# Checks that the shipped files are found as package data and that nothing is written inside
# site-packages (user data goes to the platform data folder). Run by .ci/run after the tests.
set -euo pipefail
cd "$(dirname "$0")/.."
repo="$(pwd)"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
python=${PYTHON:-python3}

echo "check_wheel: building the wheel"
"$python" -m pip wheel --quiet --no-deps -w "$work/dist" "$repo"
wheel="$(ls "$work"/dist/npst_robot-*.whl)"
echo "check_wheel: installing $(basename "$wheel") into a fresh venv"
"$python" -m venv "$work/venv"
"$work/venv/bin/python" -m pip install --quiet --upgrade pip
"$work/venv/bin/python" -m pip install --quiet "$wheel"
site="$(cd "$work" && "$work/venv/bin/python" -c 'import npst_robot, pathlib; print(pathlib.Path(npst_robot.__file__).parent)')"
before="$(find "$site" -type f ! -name '*.pyc' | sort | sha256sum)"

mkdir "$work/empty" "$work/data"
cd "$work/empty"
export XDG_DATA_HOME="$work/data"
unset NPST_ROBOT_HOME NPST_ROBOT_DATA
npst="$work/venv/bin/npst-robot"
echo "check_wheel: npst-robot run --style nervous --backend sim"
"$npst" run --style nervous --backend sim
echo "check_wheel: npst-robot demos validate"
"$npst" demos validate
"$npst" env paths --json > "$work/paths.json"
"$work/venv/bin/python" - "$work/paths.json" "$site" "$work/data" <<'PY'
import json, sys
doc, site, data = json.load(open(sys.argv[1])), sys.argv[2], sys.argv[3]
assert doc["shipped"]["chosen_by"] == "installed package", doc
assert doc["shipped"]["root"].startswith(site), doc
assert doc["user"]["runs"].startswith(data), doc
print("check_wheel: shipped files from", doc["shipped"]["root"], "; user data in", doc["user"]["home"])
PY
echo "check_wheel: with the mujoco extra, npst-robot run --style nervous --backend mujoco"
"$work/venv/bin/python" -m pip install --quiet "$wheel[mujoco]"
"$npst" run --style nervous --backend mujoco --json > "$work/mujoco.json"
"$work/venv/bin/python" - "$work/mujoco.json" <<'PY'
import json, sys
doc = json.load(open(sys.argv[1]))
readout = doc["canvas_readout"]
assert doc["backend"] == "mujoco" and doc["status"] == "complete", doc
assert readout["cells"] > 0 and not readout["not_reached"] and not readout["not_painted"], readout
print(f"check_wheel: mujoco run: {doc['steps']} steps, partial win {doc['partial_win']}, "
      f"{readout['cells']} cells painted by the physics' brush")
PY
echo "check_wheel: the TUI starts (headless) with its stylesheets"
"$work/venv/bin/python" - <<'PY'
import asyncio
from npst_robot.app.tui.app import NpstApp

async def main():
    app = NpstApp()
    async with app.run_test() as pilot:
        await pilot.pause(0.2)
        assert type(app.screen).__name__ == "RecordScreen", app.screen
        await pilot.press("5")
        await pilot.pause(0.2)
        assert type(app.screen).__name__ == "EpisodesScreen", app.screen

asyncio.run(main())
PY
[ -z "$(ls -A "$work/empty")" ] || { echo "check_wheel: files were written into the current folder" >&2; exit 1; }
ls "$work/data/npst-robot/runs/run" > /dev/null
after="$(find "$site" -type f ! -name '*.pyc' | sort | sha256sum)"
[ "$before" = "$after" ] || { echo "check_wheel: files were written inside site-packages" >&2; exit 1; }
echo "check_wheel: ok"
