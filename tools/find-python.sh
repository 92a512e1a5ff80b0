#!/bin/sh
# Print the Python interpreter that `make` builds .venv with, or one error line and exit 1.
#   tools/find-python.sh [PYTHON]
# With an argument (make PYTHON=...), that interpreter, if it is on PATH or a path to a program.
# Otherwise the first python3.X on PATH with X >= 11, oldest first: the oldest supported minor
# version is the one most likely to have wheels of every dependency.
if [ -n "$1" ]; then
    if command -v "$1" >/dev/null 2>&1; then
        command -v "$1"
        exit 0
    fi
    echo "find-python: PYTHON=$1 is not on PATH or not a program; give a Python >= 3.11" >&2
    exit 1
fi
minor=11
while [ "$minor" -le 40 ]; do
    if command -v "python3.$minor" >/dev/null 2>&1; then
        command -v "python3.$minor"
        exit 0
    fi
    minor=$((minor + 1))
done
echo "find-python: no python3.11, python3.12, ... (Python >= 3.11) on PATH; install one or run make PYTHON=/path/to/python3" >&2
exit 1
