from collections.abc import Iterator

import pytest
import torch as th


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Slow tests first, so that the two xdist workers end on short tests rather than one on a long one while the other
    waits (xdist's loadgroup sends its groups first, then the tests in this order)."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


@pytest.fixture(autouse=True)
def _isolated(monkeypatch: pytest.MonkeyPatch, tmp_path) -> Iterator[None]:
    """Every test writes its Minari datasets and SB3's logger folders under its own tmp_path (SB3 otherwise makes an
    empty ``SB3-<date>`` folder in the system's temporary folder at every ``learn``), and torch uses one thread, in the
    test's process and in those it starts: the tests' networks are tiny, and thread contention on two cores made them
    up to 20x slower."""
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "datasets"))
    monkeypatch.setenv("SB3_LOGDIR", str(tmp_path / "sb3_logs"))
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    threads = th.get_num_threads()
    th.set_num_threads(1)
    yield
    th.set_num_threads(threads)
