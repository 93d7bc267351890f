"""What a weights manifest records of the data it was trained on (:func:`provenance`). Loading
weights for a dataset, and the warning when they meet other data, is
:mod:`xhap.estimators.loading` (estimators sit above datasets; a dataset is passed in)."""

from __future__ import annotations


def provenance(ds) -> dict:
    """What a weights manifest records of the data it was trained on."""
    ix = ds.index()
    return {"dataset": ds.fingerprint, "dataset_name": ds.name,
            "dataset_root": None if ds.root is None else str(ds.root),
            "splits": ix["splits"], "split_by": ix["split_by"]}
