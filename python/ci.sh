#!/usr/bin/env bash
# CI of the Python package: a virtual environment, `pip install ./python` from this clone, pytest.
#
#   bash python/ci.sh
#
# - The venv lives in $FASTSLOW_PY_VENV (default: $HOME/.cache/fastslow-py-venv) and is reused.
# - The Rust build goes to $CARGO_TARGET_DIR when it is set (.ci/run sets it to the workspace's),
#   else to the workspace's target/: the python crate is a workspace member (same Cargo.lock), so
#   the library crates and their dependencies built by `cargo test --workspace --release` are
#   reused and only the extension module itself is compiled.
# - Exits non-zero when the install or any test fails, and when pytest collects no test (exit 5).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
start=$(date +%s)

# osqp (0.6.x, bundled C sources) needs cmake; a fresh machine lacks it.
if ! command -v cmake >/dev/null 2>&1; then
    echo "cmake not found: installing it (needed by the osqp crate)"
    if [ "$(id -u)" -eq 0 ]; then SUDO=""; else SUDO="sudo"; fi
    $SUDO apt-get update -qq
    $SUDO apt-get install -y -qq cmake
fi

PYTHON="${PYTHON:-python3}"
venv="${FASTSLOW_PY_VENV:-$HOME/.cache/fastslow-py-venv}"
if [ ! -x "$venv/bin/python" ]; then
    echo "creating the venv $venv"
    "$PYTHON" -m venv "$venv"
fi
py="$venv/bin/python"
# The maturin build backend runs the `maturin` executable from PATH.
export PATH="$venv/bin:$PATH"
export PIP_DISABLE_PIP_VERSION_CHECK=1
# The build backend and the test requirements (gymnasium: the `gym` extra; pandas and pyarrow:
# the tables are checked to load as DataFrames and Arrow tables).
"$py" -m pip install -q "maturin>=1.9,<2" numpy pytest gymnasium pandas pyarrow
t_deps=$(date +%s)

# Build and install from the clone, exactly what README's `pip install ./python` does, but with
# the venv's maturin (no isolated build environment to download each time).
"$py" -m pip install -q --no-build-isolation --no-deps --force-reinstall "$here"
t_build=$(date +%s)
"$py" -c "import fastslow, fastslow.gym; print('fastslow imported from', fastslow.__file__)"

# Run from outside the source folder, so that `import fastslow` is the installed package.
cd "$(mktemp -d)"
set +e
"$py" -m pytest -q -p no:cacheprovider --rootdir "$here" "$here/tests"
rc=$?
set -e
end=$(date +%s)
echo "python CI: deps $((t_deps - start)) s, build+install $((t_build - t_deps)) s, tests $((end - t_build)) s, total $((end - start)) s"
if [ "$rc" -eq 5 ]; then
    echo "python CI: pytest collected no tests: failing" >&2
    exit 1
fi
exit "$rc"
