"""Certificates: written, re-checked exactly, tampering rejected, malformed files refused."""

from __future__ import annotations

import copy
import json
from fractions import Fraction

import pytest

from provesafe.catalog import get_protocol
from provesafe.certify.certificate import certificate as make_certificate
from provesafe.certify.certificate import check, check_file, load
from provesafe.certify.run import certify
from provesafe.errors import InvalidCertificate
from provesafe.interpretations import Interpretation
from provesafe.params import load_params

BOX = {"v": (Fraction(0), Fraction(2)), "vL": (Fraction(0), Fraction(2))}
SCOPE = {"claims": ["braking-feasible"], "rule_keys": ["single.iv.follower-iv"], "box": BOX}


@pytest.fixture(scope="module")
def cert():
    res = certify(get_protocol("lmk"), load_params("paper"), Interpretation(), claims=["braking-feasible"],
                  rule_keys=["single.iv.follower-iv"], cells=4, depth=3, box=BOX, crosscheck=False,
                  keep_cells=True)
    return make_certificate(res)


def test_certificate_checks(cert):
    """A certificate written by the engine is valid under the exact checker."""
    res = check(json.loads(json.dumps(cert)), **SCOPE)
    assert [] == res.failures
    assert res.valid and res.certified_checked > 0


def test_changed_cell_bound_is_rejected(cert):
    """Changing one bound of one cell breaks the tiling and the bounds check."""
    bad = copy.deepcopy(cert)
    cell = next(c for c in bad["problems"][0]["cells"] if c["status"] == "certified")
    cell["bounds"][0][1] = "1/3" if cell["bounds"][0][1] != "1/3" else "1/7"
    assert not check(bad, **SCOPE).valid


def test_refuted_cell_relabelled_certified_is_rejected(cert):
    """A refuted cell claimed certified fails the exact re-bound."""
    bad = copy.deepcopy(cert)
    cell = next(c for c in bad["problems"][0]["cells"] if c["status"] == "refuted")
    cell["status"] = "certified"
    res = check(bad, **SCOPE)
    assert not res.valid
    assert any("exact bound" in f for f in res.failures)


def test_malformed_certificate_is_refused(tmp_path):
    """A file that is not a certificate raises InvalidCertificate naming the key."""
    path = tmp_path / "c.json"
    path.write_text(json.dumps({"format": "provesafe-certificate", "version": 2, "protocol": {}, "params": {}}))
    with pytest.raises(InvalidCertificate) as err:
        load(path)
    assert "problems" == err.value.field
    path.write_text("{not json")
    with pytest.raises(InvalidCertificate):
        check_file(path)


def test_a_gzip_certificate_loads_like_the_json(cert, tmp_path):
    """Reports write certificates gzip-compressed; ``load`` reads them as the plain JSON."""
    import gzip

    plain, packed = tmp_path / "c.certificate.json", tmp_path / "c.certificate.json.gz"
    text = json.dumps(cert)
    plain.write_text(text)
    packed.write_bytes(gzip.compress(text.encode(), mtime=0))
    assert load(plain) == load(packed)
