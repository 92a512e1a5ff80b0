"""An argparse parser whose errors are one line and exit code 2."""

from __future__ import annotations

import argparse


class Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"cnmpc: error: {message}\n")
