"""Domain leases: exclusive while held, and a process does not get back at once the
domain it just gave up (a participant of the previous test being torn down reached the
next test's recorder when it did)."""

from __future__ import annotations

from pgp_ros.environment import lease_domain_id


def test_a_held_domain_is_not_leased_twice_and_a_released_one_comes_last():
    with lease_domain_id() as first, lease_domain_id() as second:
        assert first.domain_id != second.domain_id
    recent = {first.domain_id, second.domain_id}
    seen = []
    for _ in range(5):  # five more leases, each given back at once
        with lease_domain_id() as lease:
            seen.append(lease.domain_id)
    assert not recent & set(seen)
    assert len(set(seen)) == len(seen)
