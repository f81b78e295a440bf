from collections.abc import Iterator

import pytest
import torch as th


@pytest.fixture(autouse=True)
def _isolated(monkeypatch: pytest.MonkeyPatch, tmp_path) -> Iterator[None]:
    """Every test writes its Minari datasets under its own tmp_path, and torch uses one thread: the tests' networks
    are tiny, and thread contention on two cores made them up to 20x slower."""
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "datasets"))
    threads = th.get_num_threads()
    th.set_num_threads(1)
    yield
    th.set_num_threads(threads)
