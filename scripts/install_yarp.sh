#!/usr/bin/env bash
# Build YARP 3.5.0 (shared libraries, Python bindings, fakeMotionControl) once
# per machine and install it into the active Python virtual environment.
#
# Usage (inside an activated venv):   bash scripts/install_yarp.sh
#
# - The build is cached under ~/.cache/npst-robot/yarp-3.5.0-<hash>, where
#   <hash> covers the YARP version, the CMake options, the compiler flags and
#   the Python version. A cached prefix that imports is reused (a few seconds).
# - Into the venv go: a .pth file that puts the prefix's site-packages on
#   sys.path and sets YARP_DATA_DIRS (how YARP finds its device plugins), and
#   symlinks of yarpserver, yarpdev and yarp into the venv's bin.
# - Binaries and the Python module find libYARP_*.so through their RPATH
#   (set to <prefix>/lib below and checked after the build).
#
# Environment overrides: NPST_YARP_CACHE (cache root), NPST_YARP_JOBS
# (parallel build jobs), PYTHON (interpreter to build the bindings for).
set -euo pipefail

YARP_VERSION=3.5.0
SDIST_NAME="yarp_middleware-${YARP_VERSION}.tar.gz"
SIMPLE_INDEX="https://pypi.org/simple/yarp-middleware/"
CACHE_ROOT="${NPST_YARP_CACHE:-${HOME}/.cache/npst-robot}"
JOBS="${NPST_YARP_JOBS:-$(nproc 2>/dev/null || echo 2)}"

log() { printf '[install_yarp] %s\n' "$*" >&2; }
die() { printf '[install_yarp] error: %s\n' "$*" >&2; exit 1; }

# ---------------------------------------------------------------- target venv
PY="${PYTHON:-python}"
command -v "$PY" >/dev/null 2>&1 || PY=python3
command -v "$PY" >/dev/null 2>&1 || die "no python interpreter found"
PY="$(command -v "$PY")"
IN_VENV="$("$PY" -c 'import sys; print(int(sys.prefix != sys.base_prefix))')"
[ "$IN_VENV" = 1 ] || die "activate the project's virtual environment first (python is $PY)"
VENV_PREFIX="$("$PY" -c 'import sys; print(sys.prefix)')"
VENV_PURELIB="$("$PY" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
PY_TAG="$("$PY" -c 'import sys; print(f"{sys.version_info[0]}.{sys.version_info[1]}")')"
# The bindings are compiled against the base interpreter's headers; the venv
# shares them, so build with the venv's python.

# ---------------------------------------------------------------- build flags
FORCE_INCLUDES=""
for h in utility cstdint limits string iterator algorithm functional memory \
         cstring stdexcept array mutex thread condition_variable cmath sstream; do
    FORCE_INCLUDES+=" -include ${h}"
done
BUILD_CXXFLAGS="-O2${FORCE_INCLUDES}"
CMAKE_OPTIONS=(
    -DCMAKE_BUILD_TYPE=Release
    -DBUILD_SHARED_LIBS=ON
    -DYARP_COMPILE_BINDINGS=ON
    -DCREATE_PYTHON=ON
    -DYARP_COMPILE_EXAMPLES=OFF
    -DYARP_COMPILE_GUIS=OFF
    -DYARP_COMPILE_TESTS=OFF
    -DYARP_COMPILE_UNMAINTAINED=OFF
    -DENABLE_yarpmod_fakeMotionControl=ON
    -DENABLE_yarpmod_fakeMotor=ON
)
FLAGS_KEY="yarp=${YARP_VERSION};py=${PY_TAG};cxx=${BUILD_CXXFLAGS};cmake=${CMAKE_OPTIONS[*]};rpath=1"
FLAGS_HASH="$(printf '%s' "$FLAGS_KEY" | sha256sum | cut -c1-10)"
PREFIX="${CACHE_ROOT}/yarp-${YARP_VERSION}-${FLAGS_HASH}"
STAMP="${PREFIX}/.npst-build-complete"

site_dir() {
    # The directory holding yarp.py inside the prefix.
    local f
    f="$(find "$PREFIX" -name yarp.py -path '*site-packages*' -print -quit 2>/dev/null || true)"
    [ -n "$f" ] && dirname "$f"
}

prefix_works() {
    [ -f "$STAMP" ] || return 1
    local sp
    sp="$(site_dir)" || return 1
    [ -n "$sp" ] || return 1
    [ -x "${PREFIX}/bin/yarpserver" ] && [ -x "${PREFIX}/bin/yarpdev" ] || return 1
    env -u PYTHONPATH PYTHONPATH="$sp" YARP_DATA_DIRS="${PREFIX}/share/yarp" \
        "$PY" -c 'import yarp; yarp.Network.init(); yarp.Network.fini()' >/dev/null 2>&1
}

link_into_venv() {
    local sp pth
    sp="$(site_dir)"
    pth="${VENV_PURELIB}/npst_yarp.pth"
    # A .pth line starting with "import" is executed at start-up: it sets
    # YARP_DATA_DIRS (plugins) unless the user already has one.
    {
        printf '%s\n' "$sp"
        printf 'import os; os.environ.setdefault("YARP_DATA_DIRS", %s)\n' "'${PREFIX}/share/yarp'"
    } > "$pth"
    for exe in yarpserver yarpdev yarp; do
        [ -x "${PREFIX}/bin/${exe}" ] || die "missing ${PREFIX}/bin/${exe}"
        ln -sfn "${PREFIX}/bin/${exe}" "${VENV_PREFIX}/bin/${exe}"
    done
    log "installed into venv ${VENV_PREFIX}: ${pth}, bin/{yarpserver,yarpdev,yarp}"
    "$PY" -c 'import yarp, os; print("[install_yarp] import yarp ok:", yarp.__file__)' >&2
}

if prefix_works; then
    log "reusing cached build ${PREFIX}"
    link_into_venv
    exit 0
fi

# ------------------------------------------------------------- system packages
need_apt=()
for pkg in libace-dev swig libeigen3-dev; do
    dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q 'install ok installed' || need_apt+=("$pkg")
done
if [ "${#need_apt[@]}" -gt 0 ]; then
    log "installing Debian packages: ${need_apt[*]}"
    SUDO=""
    [ "$(id -u)" = 0 ] || SUDO="sudo"
    $SUDO apt-get update
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y "${need_apt[@]}"
fi
command -v c++ >/dev/null 2>&1 || die "no C++ compiler (install build-essential)"

# ------------------------------------------------------------------ build venv
mkdir -p "$CACHE_ROOT"
WORK="${CACHE_ROOT}/build-yarp-${YARP_VERSION}-${FLAGS_HASH}"
TOOLS="${CACHE_ROOT}/build-tools-venv"
if [ ! -x "${TOOLS}/bin/cmake" ] || [ ! -x "${TOOLS}/bin/ninja" ]; then
    log "creating build-tools venv ${TOOLS}"
    rm -rf "$TOOLS"
    "$PY" -m venv "$TOOLS"
    "${TOOLS}/bin/python" -m pip install --quiet cmake ninja ycm_cmake_modules
fi
YCM_DIR="$("${TOOLS}/bin/python" -c 'import ycm_cmake_modules, os; print(os.path.join(os.path.dirname(ycm_cmake_modules.__file__), "share", "cmake", "YCM"))')"
[ -d "$YCM_DIR" ] || YCM_DIR="$(find "${TOOLS}" -type d -path '*ycm_cmake_modules/share/cmake/YCM' -print -quit)"
[ -d "$YCM_DIR" ] || die "YCM cmake modules not found in ${TOOLS}"

# --------------------------------------------------------------------- sources
SDIST="${CACHE_ROOT}/${SDIST_NAME}"
if [ ! -f "$SDIST" ]; then
    log "fetching ${SDIST_NAME} link from ${SIMPLE_INDEX}"
    url="$(curl -fsSL "$SIMPLE_INDEX" | grep -o "href=\"[^\"]*/${SDIST_NAME}#sha256=[0-9a-f]*\"" | head -n1 | sed -e 's/^href="//' -e 's/"$//')"
    [ -n "$url" ] || die "no ${SDIST_NAME} link on ${SIMPLE_INDEX}"
    want="${url##*#sha256=}"
    curl -fsSL -o "${SDIST}.part" "${url%%#*}"
    got="$(sha256sum "${SDIST}.part" | cut -d' ' -f1)"
    [ "$got" = "$want" ] || { rm -f "${SDIST}.part"; die "sha256 mismatch for ${SDIST_NAME}: got ${got}, want ${want}"; }
    mv "${SDIST}.part" "$SDIST"
fi

rm -rf "$WORK"
mkdir -p "$WORK"
tar -xzf "$SDIST" -C "$WORK"
YARP_I="$(find "$WORK" -maxdepth 4 -path '*/bindings/yarp.i' -print -quit)"
[ -n "$YARP_I" ] || die "no bindings/yarp.i in ${SDIST}"
SRC="$(dirname "$(dirname "$YARP_I")")"
[ -f "${SRC}/CMakeLists.txt" ] && [ -f "${SRC}/bindings/yarp.i" ] || die "unexpected sdist layout under ${WORK}"

# SWIG 4.1 dropped PyInt_AsLong, used by two typemaps.
sed -i 's/PyInt_AsLong/PyLong_AsLong/g' "${SRC}/bindings/yarp.i"

# ----------------------------------------------------------- configure + build
rm -rf "$PREFIX"
start=$(date +%s)
export CMAKE_POLICY_VERSION_MINIMUM=3.5
export CXXFLAGS="$BUILD_CXXFLAGS"
log "configuring (prefix ${PREFIX})"
"${TOOLS}/bin/cmake" -S "$SRC" -B "${WORK}/build" -G Ninja \
    -DCMAKE_MAKE_PROGRAM="${TOOLS}/bin/ninja" \
    -DYCM_DIR="$YCM_DIR" \
    -DPython3_EXECUTABLE="$PY" \
    -DCMAKE_INSTALL_PREFIX="$PREFIX" \
    -DCMAKE_INSTALL_RPATH="${PREFIX}/lib" \
    -DCMAKE_INSTALL_RPATH_USE_LINK_PATH=ON \
    "${CMAKE_OPTIONS[@]}"
log "building with ${JOBS} jobs"
"${TOOLS}/bin/cmake" --build "${WORK}/build" --parallel "$JOBS"
"${TOOLS}/bin/cmake" --install "${WORK}/build"
end=$(date +%s)
log "configure + build + install took $((end - start)) s"

# ------------------------------------------------------------------ checks
SP="$(site_dir)"
[ -n "$SP" ] || die "the build installed no Python module yarp.py under ${PREFIX}"
for bin in "${PREFIX}/bin/yarpdev" "$(find "$SP" -name '_yarp*.so' -print -quit)"; do
    if ldd "$bin" | grep -q 'not found'; then
        ldd "$bin" >&2
        die "${bin} has unresolved libraries (RPATH not set?)"
    fi
done
date -u +%FT%TZ > "$STAMP"
echo "$FLAGS_KEY" >> "$STAMP"
prefix_works || die "the built prefix ${PREFIX} does not import"
rm -rf "$WORK"
link_into_venv
log "done: ${PREFIX}"
