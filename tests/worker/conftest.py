"""Small campaigns on real SQLite files and real worker processes."""
import pytest

from grainheat.services.worker.campaign import Campaign


@pytest.fixture
def small_campaign():
    """4 RVEs of 40 disks, walls 4× faster than SPEC's (≈0.5 s each)."""
    return Campaign(name="small", particles=40, seed=7, porosities=[0.12, 0.14],
                    ratios=[1.0, 0.0], protocol={"wall_speed": 0.02})
