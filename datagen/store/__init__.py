"""The on-disk format and the learner feed: zarr and numpy only (no MuJoCo, no GL context).

    from datagen.store import EpisodeStore, SequenceDataset
"""

from datagen.store.dataset import SequenceDataset
from datagen.store.format import EpisodeStore

__all__ = ["EpisodeStore", "SequenceDataset"]
