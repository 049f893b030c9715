"""The closed loop reproduces its stored digests bit for bit (see ``tests/fingerprints.py``)."""
import json

import pytest

from tests import fingerprints as FP

STORED = json.loads(FP.STORE.read_text())


@pytest.mark.parametrize("name", sorted(FP.CASES))
def test_rollout_reproduces_its_stored_digests(name):
    got = FP.fingerprint(name)
    want = STORED[name]
    changed = sorted(k for k in want["rollout"] if got["rollout"].get(k) != want["rollout"][k])
    assert not changed, f"{name}: entries that differ: {changed}"
    assert set(got["rollout"]) == set(want["rollout"])
    assert got["episodes"] == want["episodes"]


def test_reflex_env_reproduces_its_stored_digests():
    got = FP.reflex_env_fingerprint()
    assert got == STORED["reflex_env_rough9cm"]
