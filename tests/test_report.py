"""The replication report: built from executed notebooks, it holds the provenance, the
replication table and the figures (parsed as a browser would)."""
from html.parser import HTMLParser

from bcfrepl import notebooks, paths, report


class _Collect(HTMLParser):
    def __init__(self):
        super().__init__()
        self.tags, self.text, self.imgs, self.links = [], [], [], []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        a = dict(attrs)
        if tag == "img":
            self.imgs.append(a.get("src", ""))
        if tag == "a":
            self.links.append(a.get("href", ""))

    def handle_data(self, data):
        self.text.append(data)


def test_report_has_provenance_replication_table_and_figures(tmp_path, monkeypatch):
    figs = tmp_path / "figures"
    monkeypatch.setenv("BCFREPL_FIGURES", str(figs))
    assert notebooks.run("smoke", only=["03_2", "07"]) == 0
    index = report.build(out_dir=tmp_path / "report", figures_dir=figs, build_dir=paths.BUILD)
    p = _Collect()
    p.feed(index.read_text())
    text = " ".join(p.text)
    for word in ("Provenance", "commit", "environment.lock sha256", "Replication table", "verdict (quasi-steady)",
                 "F_a at the paper's posture lag"):
        assert word in text, word
    assert p.tags.count("table") >= 2
    assert len(p.imgs) >= 2 and all(src.startswith("data:image/png;base64,") and len(src) > 1000 for src in p.imgs)
    for link in p.links:
        assert (index.parent / link).exists()
    assert "07_conclusions.html" in p.links
