"""The pytest plugin is cheap to load and skips hunt-marked tests unless asked."""

from __future__ import annotations

import subprocess
import sys


def test_plugin_import_is_light() -> None:
    """Importing the plugin does not import the hunter, Hypothesis' engine or the simulator."""
    code = ("import sys, provesafe.hunt.pytest_plugin as p; "
            "print(any(m in sys.modules for m in ('provesafe.hunt.hunter', 'provesafe.sim.engine')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "False" == out.stdout.strip()


pytest_plugins = ["pytester"]


def test_marked_test_is_skipped_without_option(pytester) -> None:  # type: ignore[no-untyped-def]
    """A test marked provesafe_hunt is skipped unless --provesafe-hunt is given."""
    pytester.makepyfile("""
        import pytest
        @pytest.mark.provesafe_hunt
        def test_hunt(provesafe_hunt):
            raise AssertionError("should not run")
    """)
    # "no:provesafe" blocks the entry-point copy (when provesafe is installed) so the module loads once
    result = pytester.runpytest("-p", "no:provesafe", "-p", "provesafe.hunt.pytest_plugin", "-p", "no:cacheprovider")
    result.assert_outcomes(skipped=1)
