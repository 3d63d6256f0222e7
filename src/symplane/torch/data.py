"""A torch ``Dataset`` over a dataset folder, and the collate function of its batches.

:class:`PlaneDataset` serves the samples of a dataset folder (:mod:`symplane.dataset`) as
:class:`~symplane.augment.DetectionSample`: one per registered image, optionally brought to a
backbone's input size (:func:`~symplane.augment.fit_size`: sides multiples of 14, ``K``, points
and planes kept consistent) and augmented as the paper trains
(:func:`~symplane.augment.augment`: random centre crop, horizontal flip with the planes
mirrored, colour jitter), from a random stream fixed by ``(seed, epoch, index)``, so that the
same sample gets the same augmentation in every worker process and on every rank.
:func:`collate_samples` stacks samples of one size into a :class:`PlaneBatch`, padding the
planes (images hold different numbers of planes) with a mask. With
``torch.utils.data.DistributedSampler`` the dataset shards over ranks as any other.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor

from .._internal.backend import to_host
from .._internal.checks import check_int
from ..augment import DetectionSample, augment, fit_size
from ..augment._sample import check_sample
from ..dataset import SPLITS, DatasetIndex, SampleRecord, read_dataset
from ..errors import ArgumentTypeError, InvalidArgumentError, ShapeError
from ..plane import Plane
from ._checks import check_bool

__all__ = ["PlaneBatch", "PlaneDataset", "collate_samples"]


@dataclass(frozen=True, eq=False)
class PlaneBatch:
    """Samples of one size stacked for a training step; planes padded to the largest count.

    Attributes
    ----------
    images : Tensor
        ``[B, 3, H, W]`` in ``[0, 1]`` (uint8 images divided by 255), ``float32``.
    points : Tensor
        ``[B, H, W, 3]`` camera-frame points, in the collate's ``dtype``.
    valid : Tensor
        ``[B, H, W]`` bool.
    K : Tensor
        ``[B, 3, 3]`` float64 intrinsics (identity for samples without ``K``).
    planes : Tensor
        ``[B, P, 4]`` float64 rows ``[nx, ny, nz, d]``, ``P`` the largest count of the batch;
        padding rows are 0.
    plane_mask : Tensor
        ``[B, P]`` bool: which rows are planes.
    visible : Tensor
        ``[B, P]`` bool visibility (False on padding, and where a sample has none).

    Shapes
    ------
    - see the attributes

    Examples
    --------
    >>> s = DetectionSample(np.zeros((2, 2, 3), np.uint8), np.ones((2, 2, 3)),
    ...                     np.ones((2, 2), bool), Plane([[1.0, 0, 0]], [0.5]),
    ...                     np.array([True]))
    >>> b = collate_samples([s, s])
    >>> tuple(b.images.shape), tuple(b.planes.shape), len(b), b.plane_list()[0].shape
    ((2, 3, 2, 2), (2, 1, 4), 2, (1,))
    """

    images: Tensor
    points: Tensor
    valid: Tensor
    K: Tensor
    planes: Tensor
    plane_mask: Tensor
    visible: Tensor

    def __len__(self) -> int:
        return int(self.images.shape[0])

    def plane_list(self) -> list[Plane[Tensor]]:
        """The planes of each sample, unpadded: a list of ``B`` torch Planes ``(P_i,)``."""
        out = []
        for eq, m in zip(self.planes, self.plane_mask, strict=True):
            rows = eq[m]
            out.append(Plane.from_unit(rows[:, :3], rows[:, 3], validate=False))
        return out


def collate_samples(
    samples: Sequence[DetectionSample[Any]], *, dtype: torch.dtype = torch.float32
) -> PlaneBatch:
    """Stack samples of one size into a :class:`PlaneBatch` (a ``DataLoader``'s ``collate_fn``).

    Parameters
    ----------
    samples : sequence of DetectionSample
        At least one; numpy or torch, all of the same image size.
    dtype : torch.dtype
        Floating dtype of ``points`` (images are always float32, planes and ``K`` float64).

    Returns
    -------
    PlaneBatch
        The batch, on the host.

    Raises
    ------
    ShapeError
        If the samples differ in size (the message names both; bring them to one size with
        :func:`~symplane.augment.fit_size`, e.g. ``PlaneDataset(size=...)``).
    InvalidArgumentError
        If ``samples`` is empty.
    ArgumentTypeError
        If an item is not a DetectionSample or ``dtype`` not a floating torch dtype.

    Shapes
    ------
    - see :class:`PlaneBatch`

    Examples
    --------
    >>> a = DetectionSample(np.zeros((2, 2, 3), np.uint8), np.ones((2, 2, 3)),
    ...                     np.ones((2, 2), bool), Plane([[1.0, 0, 0], [0, 1.0, 0]], [0.5, 0]),
    ...                     np.array([True, False]))
    >>> b = DetectionSample(np.zeros((2, 2, 3), np.uint8), np.ones((2, 2, 3)),
    ...                     np.ones((2, 2), bool), Plane([[1.0, 0, 0]], [0.5]), np.array([True]))
    >>> batch = collate_samples([a, b])
    >>> batch.plane_mask.tolist(), batch.visible.tolist()
    ([[True, True], [True, False]], [[True, False], [True, False]])
    """
    func = "collate_samples"
    if isinstance(samples, DetectionSample) or not isinstance(samples, Sequence):
        raise ArgumentTypeError(
            f"{func}: `samples` must be a sequence of DetectionSample; got {type(samples).__name__}"
        )
    if not samples:
        raise InvalidArgumentError(f"{func}: `samples` is empty")
    if not isinstance(dtype, torch.dtype) or not dtype.is_floating_point:
        raise ArgumentTypeError(f"{func}: `dtype` must be a floating torch dtype; got {dtype!r}")
    for i, s in enumerate(samples):
        check_sample(s, f"{func}: samples[{i}]")
    size = tuple(samples[0].image.shape[:2])
    for i, s in enumerate(samples):
        if tuple(s.image.shape[:2]) != size:
            raise ShapeError(
                f"{func}: samples[{i}] is {tuple(s.image.shape[:2])} pixels, samples[0] {size}; "
                "a batch needs one size (PlaneDataset(size=...) or symplane.augment.fit_size)"
            )
    n = max(int(s.planes.shape[0]) for s in samples)
    b = len(samples)
    planes = torch.zeros(b, n, 4, dtype=torch.float64)
    mask = torch.zeros(b, n, dtype=torch.bool)
    visible = torch.zeros(b, n, dtype=torch.bool)
    images, points, valid, ks = [], [], [], []
    for i, s in enumerate(samples):
        img = torch.as_tensor(to_host(s.image, widen_half=True))
        img = img.float() / 255.0 if img.dtype == torch.uint8 else img.float()
        images.append(img.permute(2, 0, 1))
        points.append(torch.as_tensor(to_host(s.points, widen_half=True)).to(dtype))
        valid.append(torch.as_tensor(to_host(s.valid)))
        ks.append(torch.eye(3, dtype=torch.float64) if s.K is None else torch.from_numpy(s.K))
        p = int(s.planes.shape[0])
        normal = np.asarray(s.planes.normal, np.float64).reshape(p, 3)
        offset = np.asarray(s.planes.offset, np.float64).reshape(p, 1)
        planes[i, :p] = torch.from_numpy(np.concatenate([normal, offset], axis=1))
        mask[i, :p] = True
        if s.visible is not None:
            visible[i, :p] = torch.from_numpy(np.asarray(s.visible, bool))
    return PlaneBatch(
        torch.stack(images).contiguous(),
        torch.stack(points),
        torch.stack(valid),
        torch.stack(ks),
        planes,
        mask,
        visible,
    )


class PlaneDataset(torch.utils.data.Dataset[DetectionSample[Any]]):
    """The samples of a dataset folder as a torch ``Dataset`` of DetectionSample.

    Item ``i`` is the ``i``-th sample of the chosen split(s), read from disk on access
    (:meth:`symplane.dataset.DatasetIndex.load`: every file checked), then in this order:

    1. with ``size``, :func:`~symplane.augment.fit_size` (aspect-preserving resize and centre
       crop to ``size``, sides multiples of 14);
    2. with ``augment=True``, :func:`~symplane.augment.augment` at that size, with the
       generator ``numpy.random.default_rng([seed, epoch, i])``: the same for a given sample
       and epoch in any worker or process (:meth:`set_epoch` changes it, as
       ``DistributedSampler.set_epoch`` changes the order);
    3. ``transform(sample)``, when given.

    Batch the items with :func:`collate_samples` (``DataLoader(dataset, batch_size=8,
    collate_fn=collate_samples)``).

    Parameters
    ----------
    folder : str or Path
        The dataset folder (or a :class:`~symplane.dataset.DatasetIndex` read already).
    split : str or sequence of str, optional
        Keep the samples of these splits (``"train"``, ``"val"``, ``"test"``); default all.
    size : int or (int, int), optional
        The output size, each side a multiple of 14 (an int: the longer side).
    augment : bool
        Apply the paper's training augmentation.
    seed : int
        Seed of the augmentation, ``>= 0``.
    transform : callable, optional
        ``DetectionSample -> DetectionSample``, applied last.

    Attributes
    ----------
    index : DatasetIndex
        The folder's checked index.
    indices : list of int
        The dataset's samples, as indices into ``index.samples``.

    Raises
    ------
    FileFormatError
        If the folder's ``index.json`` is missing, of another format or version, or wrong,
        or a sample's file is missing (the message names the file); a damaged or
        inconsistent sample raises when it is read.
    InvalidArgumentError
        If a split is unknown, ``size`` not a multiple of 14, ``seed`` negative, or
        ``transform`` not callable (:class:`~symplane.errors.ArgumentTypeError`).

    Shapes
    ------
    - ``len(dataset)``: the samples of the split(s); items as
      :class:`~symplane.augment.DetectionSample`

    Examples
    --------
    >>> import tempfile
    >>> from symplane.dataset import DatasetEntry, write_dataset
    >>> s = DetectionSample(np.zeros((30, 40, 3), np.uint8), np.ones((30, 40, 3)),
    ...                     np.ones((30, 40), bool), Plane([[1.0, 0, 0]], [0.5]),
    ...                     np.array([True]), np.eye(3))
    >>> root = tempfile.mkdtemp() + "/d"
    >>> _ = write_dataset(root, [DatasetEntry("a", f"v{i}", s) for i in range(3)])
    >>> data = PlaneDataset(root, size=28, augment=True)
    >>> len(data), data[0].image.shape
    (3, (28, 28, 3))
    >>> loader = torch.utils.data.DataLoader(data, batch_size=2, collate_fn=collate_samples)
    >>> tuple(next(iter(loader)).images.shape)
    (2, 3, 28, 28)
    """

    def __init__(
        self,
        folder: str | Path | DatasetIndex,
        *,
        split: str | Sequence[str] | None = None,
        size: int | tuple[int, int] | None = None,
        augment: bool = False,
        seed: int = 0,
        transform: Callable[[DetectionSample[Any]], DetectionSample[Any]] | None = None,
    ) -> None:
        func = "PlaneDataset"
        self.index = folder if isinstance(folder, DatasetIndex) else read_dataset(folder)
        if split is not None:
            if not isinstance(split, (str, list, tuple)):
                raise InvalidArgumentError(
                    f"{func}: `split` must be a split name, a list of them or None; got {split!r}"
                )
            for s in [split] if isinstance(split, str) else list(split):
                if not isinstance(s, str) or s not in SPLITS:
                    raise InvalidArgumentError(
                        f"{func}: `split` must be one of {', '.join(map(repr, SPLITS))} (or a "
                        f"list of them); got {s!r}"
                    )
        self.indices = self.index.select(split)
        if size is not None:
            probe: DetectionSample[Any] = DetectionSample(
                np.zeros((14, 14, 3), np.uint8),
                np.zeros((14, 14, 3)),
                np.zeros((14, 14), bool),
                Plane.from_unit(np.zeros((0, 3)), np.zeros(0), validate=False),
            )
            fit_size(probe, size)  # raises on a bad size, naming it
        self.size = size
        self.augment = check_bool(augment, func, "augment")
        self.seed = check_int(seed, func, "seed", low=0)
        if transform is not None and not callable(transform):
            raise ArgumentTypeError(
                f"{func}: `transform` must be callable or None; got {type(transform).__name__}"
            )
        self.transform = transform
        self.epoch = 0

    def __len__(self) -> int:
        return len(self.indices)

    def record(self, i: int) -> SampleRecord:
        """The index record of item ``i`` (scene, frame name, split, tags).

        Parameters
        ----------
        i : int
            The item.

        Returns
        -------
        SampleRecord
            Its record.

        Raises
        ------
        InvalidArgumentError
            If ``i`` is out of range.
        """
        n = len(self.indices)
        k = check_int(i, "PlaneDataset.record", "i", low=-n, high=n - 1)
        return self.index.samples[self.indices[k]]

    def set_epoch(self, epoch: int) -> None:
        """Use the augmentation stream of ``epoch`` (``>= 0``) from now on.

        Parameters
        ----------
        epoch : int
            The epoch.

        Raises
        ------
        InvalidArgumentError
            If ``epoch`` is not an int ``>= 0``.
        """
        self.epoch = check_int(epoch, "PlaneDataset.set_epoch", "epoch", low=0)

    def __getitem__(self, i: int) -> DetectionSample[Any]:
        rec = self.record(i)
        sample = self.index.load(rec.index)
        if self.size is not None:
            sample = fit_size(sample, self.size)
        if self.augment:
            rng = np.random.default_rng([self.seed, self.epoch, rec.index])
            sample = augment(sample, rng, size=tuple(sample.image.shape[:2]))
        if self.transform is not None:
            sample = self.transform(sample)
        return sample
