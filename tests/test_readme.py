"""The README's generated tables are what the code computes now (recomputed here, quick profile)."""
import importlib.util
import re

from bcfrepl import paths
from bcfrepl.replication import cached_study, held_out_table, models, replication_table

_spec = importlib.util.spec_from_file_location("update_readme", paths.ROOT / "scripts" / "update_readme.py")
update_readme = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(update_readme)


def _block(name):
    text = (paths.ROOT / "README.md").read_text()
    m = re.search(rf"<!-- BEGIN {name} -->\n(.*?)\n<!-- END {name} -->", text, re.S)
    assert m, f"README has no {name} block"
    return m.group(1)


def test_readme_replication_table_matches_the_computation():
    studies = {name: cached_study(p, "quick") for name, p in models(include_uncalibrated=True).items()}
    assert _block("replication") == update_readme.replication_block(replication_table(studies))


def test_readme_calibration_table_matches_the_computation(tmp_path, monkeypatch):
    studies = {name: cached_study(p, "quick") for name, p in models(include_uncalibrated=True).items()
               if name in ("uncalibrated", "quasi-steady")}
    studies = {("calibrated" if k == "quasi-steady" else k): v for k, v in studies.items()}
    held_out_table(studies).to_csv(tmp_path / "table_calibration_held_out.csv", index=False)
    monkeypatch.setattr(update_readme, "FIG", tmp_path)
    assert _block("calibration-summary") == update_readme.calibration_summary()
