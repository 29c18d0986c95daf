"""The adjusted model RRA writes: the source text with the changed values substituted (every
other byte kept), the same model as the parsed tree's serialization, and the tree fallback
where the text is ambiguous."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from biomech.errors import DataError
from biomech.io.osim_adjust import write_adjusted_model
from biomech.tools.load import load_model

ROOT = Path(__file__).resolve().parents[1]
SOURCES = [ROOT / "data" / "gait2392" / "subject01_simbody.osim",  # OpenSim 4 layout
           ROOT / "data" / "gait10dof18musc" / "subject01.osim"]  # developed on neither


@pytest.mark.parametrize("source", SOURCES, ids=lambda p: p.name)
def test_adjusted_model_keeps_the_source_text_and_changes_the_values(source, tmp_path):
    model = load_model(source, muscles=False)
    names = [b.name for b in model.spec.bodies]
    body = "torso" if "torso" in names else names[-1]
    com = np.array([0.0123456789, -0.25, 1e-3])
    masses = {b.name: b.mass * 1.01 for b in model.spec.bodies}
    out = write_adjusted_model(source, tmp_path / "adjusted.osim", masses=masses, mass_centers={body: com})
    again = load_model(out, muscles=False)
    for b in again.spec.bodies:
        assert b.mass == masses[b.name]
        if b.name == body:
            assert np.array_equal(b.com, com)
    src, new = source.read_text().splitlines(), out.read_text().splitlines()
    assert len(src) == len(new)
    changed = [i for i, (a, b) in enumerate(zip(src, new)) if a != b]
    assert all("<mass>" in new[i] or "<mass_center>" in new[i] for i in changed)
    assert len(changed) == len(masses) + 1
    # the tree's serialization (the fallback, here forced by a rename) is the same model
    renamed = write_adjusted_model(source, tmp_path / "renamed.osim", masses=masses, mass_centers={body: com},
                                   name="adjusted")
    third = load_model(renamed, muscles=False)
    assert [b.mass for b in third.spec.bodies] == [b.mass for b in again.spec.bodies]
    assert np.array_equal(third.spec.bodies[names.index(body)].com, com)
    assert "adjusted" in renamed.read_text()[:2000]


def test_a_commented_out_body_takes_the_tree_path(tmp_path):
    source = SOURCES[0]
    text = source.read_text()
    start = text.index('<Body name="torso">')
    copy = tmp_path / "commented.osim"
    # a commented copy of the torso's start tag before the real one: the text is ambiguous
    copy.write_text(text[:start] + '<!-- <Body name="torso"> -->' + text[start:])
    out = write_adjusted_model(copy, tmp_path / "adjusted.osim", mass_centers={"torso": [0.1, 0.2, 0.3]})
    torso = next(b for b in load_model(out, muscles=False).spec.bodies if b.name == "torso")
    assert np.array_equal(torso.com, [0.1, 0.2, 0.3])


def test_unknown_body_is_refused(tmp_path):
    with pytest.raises(DataError, match="no Body 'trunk'"):
        write_adjusted_model(SOURCES[0], tmp_path / "x.osim", mass_centers={"trunk": [0, 0, 0]})
    assert not (tmp_path / "x.osim").exists()


def test_a_malformed_model_is_refused(tmp_path):
    """The text route checks the source is well-formed XML (as the tree route's parse does)."""
    bad = tmp_path / "bad.osim"
    text = SOURCES[0].read_text()
    bad.write_text(text[:len(text) // 2])
    with pytest.raises(DataError, match="not a readable XML model file"):
        write_adjusted_model(bad, tmp_path / "x.osim", mass_centers={"torso": [0, 0, 0]})
    assert not (tmp_path / "x.osim").exists()
