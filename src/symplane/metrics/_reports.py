"""Aggregation of image records into per-scene and overall scores, and their report tables.

:class:`SceneSummary`, :class:`Summary` (Markdown and CSV output), :func:`summarize` and
:func:`table1_markdown`.

Private module of :mod:`symplane.metrics` (import from there).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._internal.checks import check_iterable
from .._internal.types import FloatArray
from ..errors import ArgumentTypeError, InvalidArgumentError
from ._evaluate import ImageRecord
from ._scores import ARCHSYM_THRESHOLDS_DEG, DistanceRecord, Mode

__all__ = ["SceneSummary", "Summary", "summarize", "table1_markdown"]


def _median(x: FloatArray, kind: str) -> float:
    x = np.sort(x[np.isfinite(x)])
    if x.size == 0:
        return math.nan
    if kind == "upper":
        return float(x[x.size // 2])
    return float(np.median(x))


def _nanmean(x: FloatArray) -> float:
    x = x[np.isfinite(x)]
    return float(x.mean()) if x.size else math.nan


@dataclass(frozen=True, eq=False, slots=True)
class SceneSummary:
    """Aggregated scores of one scene (or of the whole benchmark).

    Attributes
    ----------
    name : str
        Scene name (``"overall"`` for the benchmark row).
    n_images : int
        Images aggregated.
    n_both : int
        Images with both predictions and GT (those entering the angle statistics).
    geodesic : DistanceRecord
        Aggregated geodesic distance (degrees).
    dense : DistanceRecord or None
        Aggregated dense error, when the records have one.
    fscore : ndarray
        Mean F at each threshold.
    precision, recall : ndarray or None
        Mean :attr:`ImageRecord.precision` and :attr:`ImageRecord.recall` at each threshold,
        aggregated like F (images where they are undefined, NaN, are skipped). They split F:
        an image's ``F = 2PR / (P + R)``, though the means of P and R need not give the mean F.
        None only for a summary built without them.
    planes_per_image, gt_per_image, visible_gt_per_image : float
        Mean numbers of predicted, GT and visible GT planes per image, aggregated like F
        (NaN for no images).
    duplicates_per_image : float or None
        Mean :attr:`ImageRecord.n_duplicates` per image, over the records that counted them;
        None when none did (``evaluate(..., duplicate_tol=...)``).

    Shapes
    ------
    - ``fscore``, ``precision``, ``recall``: ``(T,)``

    Examples
    --------
    >>> from symplane.metrics import evaluate, summarize
    >>> x, y = [1.0, 0, 0], [0, 1.0, 0]
    >>> row = summarize([evaluate([x, y, x], [x, y], scene="s", thresholds_deg=[5.0])]).scenes[0]
    >>> row.n_images, row.precision, row.recall, row.planes_per_image, row.gt_per_image
    (1, array([0.66666667]), array([1.]), 3.0, 2.0)
    """

    name: str
    n_images: int
    n_both: int
    geodesic: DistanceRecord
    dense: DistanceRecord | None
    fscore: FloatArray
    precision: FloatArray | None = None
    recall: FloatArray | None = None
    planes_per_image: float = math.nan
    gt_per_image: float = math.nan
    visible_gt_per_image: float = math.nan
    duplicates_per_image: float | None = None


def _fmt(x: float, digits: int) -> str:
    return "–" if not math.isfinite(x) else f"{x:.{digits}f}"


@dataclass(frozen=True, eq=False, slots=True)
class Summary:
    """The benchmark aggregation of :func:`summarize`, printable as Markdown or CSV.

    Attributes
    ----------
    mode : {"archsym", "reflect3d"}
        The definition used.
    thresholds_deg : tuple of float
        F thresholds.
    scenes : tuple of SceneSummary
        Per-scene rows, in order of first appearance.
    overall : SceneSummary
        The benchmark row.
    median : {"numpy", "upper"}
        The median convention used for ``"archsym"``.

    Shapes
    ------
    - ``len(scenes)``: number of scenes

    Examples
    --------
    >>> from symplane.metrics import evaluate, summarize
    >>> s = summarize([evaluate([[1.0, 0, 0]], [[1.0, 0, 0]], scene="s")])
    >>> print(s.to_markdown("ours"))
    | Method | Geodesic (°) ↓ | F@1° ↑ | F@5° ↑ | F@15° ↑ |
    |---|---|---|---|---|
    | ours | 0.00 | 1.000 | 1.000 | 1.000 |
    """

    mode: Mode
    thresholds_deg: tuple[float, ...]
    scenes: tuple[SceneSummary, ...]
    overall: SceneSummary
    median: str

    @property
    def has_dense(self) -> bool:
        """Whether the records carried a dense error."""
        return self.overall.dense is not None

    def to_markdown(self, method: str = "method") -> str:
        """The overall row as a Markdown table shaped like the paper's Table 1.

        Parameters
        ----------
        method : str
            The row label.

        Returns
        -------
        str
            A Markdown table.

        Examples
        --------
        >>> from symplane.metrics import evaluate, summarize
        >>> s = summarize([evaluate([[1.0, 0, 0]], [[0, 1.0, 0]], thresholds_deg=[5.0])])
        >>> print(s.to_markdown("ours").splitlines()[-1])
        | ours | 90.00 | 0.000 |
        """
        if not isinstance(method, str):
            raise ArgumentTypeError(
                f"Summary.to_markdown: `method` must be a str; got {type(method).__name__} "
                f"{method!r}"
            )
        return table1_markdown({method: self})

    def per_scene_markdown(self) -> str:
        """Per-scene Markdown table (one row per scene, then the overall row).

        Returns
        -------
        str
            The table: the columns of :meth:`to_markdown` after a scene name and an image
            count, one row per scene, then the overall row in bold.

        Examples
        --------
        >>> from symplane.metrics import evaluate, summarize
        >>> recs = [evaluate([[1.0, 0, 0]], [[1.0, 0, 0]], scene=s, thresholds_deg=[5.0])
        ...         for s in ("a", "b")]
        >>> print(summarize(recs).per_scene_markdown().splitlines()[2])
        | a | 1 | 0.00 | 1.000 |
        """
        head = _md_header(self, "Scene", "Images")
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for row in (*self.scenes, self.overall):
            label = f"**{row.name}**" if row is self.overall else row.name
            cells = [label, str(row.n_images), *_md_cells(self, row)]
            lines.append("| " + " | ".join(cells) + " |")
        return "\n".join(lines)

    def to_csv(self) -> str:
        """All rows (scenes, then ``overall``) as CSV with full precision.

        Returns
        -------
        str
            CSV text with a header line.

        Examples
        --------
        >>> from symplane.metrics import evaluate, summarize
        >>> s = summarize([evaluate([[1.0, 0, 0]], [[1.0, 0, 0]], scene="a", thresholds_deg=[5.0])])
        >>> print(s.to_csv().splitlines()[0])
        scene,n_images,n_both,geodesic,geodesic_exactness,geodesic_completeness,f@5
        """
        head = ["scene", "n_images", "n_both", "geodesic", "geodesic_exactness",
                "geodesic_completeness"]  # fmt: skip
        if self.has_dense:
            head += ["dense", "dense_exactness", "dense_completeness"]
        head += [f"f@{t:g}" for t in self.thresholds_deg]
        lines = [",".join(head)]
        for row in (*self.scenes, self.overall):
            vals: list[float] = [
                row.geodesic.value,
                row.geodesic.exactness,
                row.geodesic.completeness,
            ]
            if self.has_dense:
                dn = row.dense or DistanceRecord(math.nan, math.nan, math.nan)
                vals += [dn.value, dn.exactness, dn.completeness]
            vals += [float(f) for f in row.fscore]
            name = row.name.replace('"', '""')
            name = f'"{name}"' if ("," in name or '"' in name) else name
            lines.append(",".join([name, str(row.n_images), str(row.n_both), *map(repr, vals)]))
        return "\n".join(lines) + "\n"


# The Markdown columns shared by ``Summary.per_scene_markdown`` (a row per scene) and
# ``table1_markdown`` (a row per method): module functions over a summary's public attributes,
# so that ``table1_markdown`` needs nothing private of ``Summary``.
def _md_header(summary: Summary, *first: str) -> list[str]:
    """Column titles: ``first``, the geodesic error, the dense error if any, F per threshold."""
    cols = [*first, "Geodesic (°) ↓"]
    if summary.has_dense:
        cols.append("Dense ↓")
    cols += [f"F@{t:g}° ↑" for t in summary.thresholds_deg]
    return cols


def _md_cells(summary: Summary, row: SceneSummary) -> list[str]:
    """The cells of ``row`` under :func:`_md_header`'s columns, less the leading label ones."""
    cells = [_fmt(row.geodesic.value, 2)]
    if summary.has_dense:
        cells.append(_fmt(row.dense.value if row.dense else math.nan, 4))
    cells += [_fmt(float(f), 3) for f in row.fscore]
    return cells


def table1_markdown(summaries: Mapping[str, Summary]) -> str:
    """A Markdown table like the paper's Table 1: one row per method, overall scores.

    Parameters
    ----------
    summaries : mapping of str to Summary
        Method name → its summary (same thresholds and dense availability for all).

    Returns
    -------
    str
        A Markdown table.

    Raises
    ------
    ValueError
        If the summaries disagree on thresholds or on dense availability, or none is given.

    Shapes
    ------
    - one row per entry of ``summaries``

    Examples
    --------
    >>> from symplane.metrics import evaluate, summarize
    >>> a = summarize([evaluate([[1.0, 0, 0]], [[1.0, 0, 0]], thresholds_deg=[5.0])])
    >>> print(table1_markdown({"ours": a, "copy": a}).splitlines()[-1])
    | copy | 0.00 | 1.000 |
    """
    func = "table1_markdown"
    if not isinstance(summaries, Mapping):
        raise ArgumentTypeError(
            f"{func}: `summaries` must be a mapping of method name to Summary; got "
            f"{type(summaries).__name__}"
        )
    items = list(summaries.items())
    if not items:
        raise InvalidArgumentError("table1_markdown: `summaries` is empty")
    for key, value in items:
        if not isinstance(key, str) or not isinstance(value, Summary):
            raise ArgumentTypeError(
                f"{func}: `summaries` must map str to Summary; got {type(key).__name__} -> "
                f"{type(value).__name__}"
            )
    first = items[0][1]
    for _, s in items:
        if s.thresholds_deg != first.thresholds_deg or s.has_dense != first.has_dense:
            raise InvalidArgumentError(
                "table1_markdown: summaries differ in thresholds or dense columns"
            )
    head = _md_header(first, "Method")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, s in items:
        lines.append("| " + " | ".join([name, *_md_cells(s, s.overall)]) + " |")
    return "\n".join(lines)


def _aggregate(
    name: str, recs: Sequence[ImageRecord], mode: Mode, median: str, n_t: int, dense: bool
) -> SceneSummary:
    def arr(get: Any) -> FloatArray:
        return np.array([get(r) for r in recs], dtype=np.float64)

    fs = np.array([r.fscore for r in recs], dtype=np.float64).reshape(len(recs), n_t)
    both = np.array([r.n_pred > 0 and r.n_gt > 0 for r in recs], dtype=bool)
    if mode == "reflect3d":
        fmean = fs.mean(axis=0) if len(recs) else np.zeros(n_t)

        def agg(x: FloatArray) -> float:
            x = x[both]
            return float(x.mean()) if x.size else 0.0

    else:
        fmean = np.array([_nanmean(fs[:, t]) for t in range(n_t)])

        def agg(x: FloatArray) -> float:
            return _median(x, median)

    geo = DistanceRecord(
        agg(arr(lambda r: r.geodesic.exactness)),
        agg(arr(lambda r: r.geodesic.completeness)),
        agg(arr(lambda r: r.geodesic.value)),
    )
    dn = None
    if dense:
        nan = DistanceRecord(math.nan, math.nan, math.nan)
        dn = DistanceRecord(
            agg(arr(lambda r: (r.dense or nan).exactness)),
            agg(arr(lambda r: (r.dense or nan).completeness)),
            agg(arr(lambda r: (r.dense or nan).value)),
        )
    prec = np.array([r.precision for r in recs], dtype=np.float64).reshape(len(recs), n_t)
    rec = np.array([r.recall for r in recs], dtype=np.float64).reshape(len(recs), n_t)
    dups = np.array([r.n_duplicates for r in recs if r.n_duplicates is not None], np.float64)
    return SceneSummary(
        name,
        len(recs),
        int(both.sum()),
        geo,
        dn,
        fmean,
        np.array([_nanmean(prec[:, t]) for t in range(n_t)]),
        np.array([_nanmean(rec[:, t]) for t in range(n_t)]),
        _nanmean(arr(lambda r: r.n_pred)),
        _nanmean(arr(lambda r: r.n_gt)),
        _nanmean(arr(lambda r: r.n_visible)),
        _nanmean(dups) if dups.size else None,
    )


def summarize(records: Iterable[ImageRecord], *, median: str = "numpy") -> Summary:
    """Aggregate image records into per-scene and overall scores, as in the paper.

    ``"archsym"``: per scene, the median over images of the geodesic and dense errors (each of
    value, exactness and completeness separately, NaN images skipped) and the mean of F (NaN F
    skipped); overall, the mean over scenes of the scene values (NaN scenes skipped).
    ``"reflect3d"``: plain means over images, per scene and overall (the overall row pools all
    images, it does not average scenes); angle means use only images with both predictions and
    GT and are 0 when there is none; F means count every image (empty ones as 0).

    Beside the paper's scores, every row carries what the F-score hides: precision and recall
    at each threshold, the mean numbers of predicted, GT and visible GT planes per image and,
    when the records counted them, near-duplicate prediction pairs per image. They are
    aggregated like F (per-image values; images where precision or recall is undefined are
    skipped).

    Parameters
    ----------
    records : iterable of ImageRecord
        Records of one method, all with the same mode and thresholds.
    median : {"numpy", "upper"}
        ``"numpy"``: the mean of the two middle values for an even count; ``"upper"``: NeRD's
        ``sorted[n // 2]``.

    Returns
    -------
    Summary
        Per-scene rows (first-appearance order) and the overall row. No records give no scenes
        and an overall row of NaN (``"archsym"``) or 0 (``"reflect3d"``) with ``n_images = 0``.

    Raises
    ------
    ValueError
        If the records mix modes or thresholds, or ``median`` is unknown.

    Shapes
    ------
    - ``Summary.scenes``: one entry per scene

    Examples
    --------
    >>> from symplane.metrics import evaluate, summarize
    >>> x, y = [1.0, 0, 0], [0, 1.0, 0]
    >>> recs = [evaluate([x], [x, y], scene="s", thresholds_deg=[5.0]),
    ...         evaluate(np.zeros((0, 3)), [x], scene="s", thresholds_deg=[5.0])]
    >>> s = summarize(recs)
    >>> s.overall.fscore, s.overall.geodesic.value, s.overall.n_both
    (array([0.33333333]), 22.5, 1)
    """
    func = "summarize"
    if median not in ("numpy", "upper"):
        raise InvalidArgumentError(f"{func}: `median` must be 'numpy' or 'upper'; got {median!r}")
    recs = check_iterable(
        records, func, "records", expected="an iterable of ImageRecord", show=False
    )
    for r in recs:
        if not isinstance(r, ImageRecord):
            raise ArgumentTypeError(
                f"{func}: `records` must hold ImageRecord items; got {type(r).__name__}"
            )
    if not recs:
        thr = ARCHSYM_THRESHOLDS_DEG
        empty = SceneSummary(
            "overall", 0, 0, DistanceRecord(math.nan, math.nan, math.nan), None,
            np.full(len(thr), math.nan),
        )  # fmt: skip
        return Summary("archsym", thr, (), empty, median)
    mode, thr = recs[0].mode, recs[0].thresholds_deg
    for r in recs:
        if r.mode != mode or r.thresholds_deg != thr:
            raise InvalidArgumentError(
                f"{func}: records mix modes or thresholds ({mode!r}, {thr}) vs "
                f"({r.mode!r}, {r.thresholds_deg})"
            )
    dense = any(r.dense is not None for r in recs)
    groups: dict[str, list[ImageRecord]] = {}
    for r in recs:
        groups.setdefault(r.scene, []).append(r)
    scenes = tuple(
        _aggregate(k, v, mode, median=median, n_t=len(thr), dense=dense) for k, v in groups.items()
    )
    if mode == "reflect3d":
        overall = _aggregate("overall", recs, mode, median=median, n_t=len(thr), dense=dense)
    else:

        def over(get: Any) -> float:
            return _nanmean(np.array([get(s) for s in scenes], dtype=np.float64))

        geo = DistanceRecord(
            over(lambda s: s.geodesic.exactness),
            over(lambda s: s.geodesic.completeness),
            over(lambda s: s.geodesic.value),
        )
        dn = None
        if dense:
            dn = DistanceRecord(
                over(lambda s: s.dense.exactness),
                over(lambda s: s.dense.completeness),
                over(lambda s: s.dense.value),
            )

        def per_t(get: Any) -> FloatArray:
            return np.array([over(lambda s, t=t: get(s)[t]) for t in range(len(thr))])

        dups = [s.duplicates_per_image for s in scenes if s.duplicates_per_image is not None]
        overall = SceneSummary(
            "overall",
            len(recs),
            sum(s.n_both for s in scenes),
            geo,
            dn,
            per_t(lambda s: s.fscore),
            per_t(lambda s: s.precision),
            per_t(lambda s: s.recall),
            over(lambda s: s.planes_per_image),
            over(lambda s: s.gt_per_image),
            over(lambda s: s.visible_gt_per_image),
            _nanmean(np.array(dups, np.float64)) if dups else None,
        )
    return Summary(mode, thr, scenes, overall, median)
