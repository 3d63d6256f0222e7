"""The annotation pipeline: symmetry planes of a building from a collection of images.

The paper's dataset-curation pipeline as reusable parts: pair selection
(:mod:`~symplane.annotate.pairs`), matching an image against flipped images
(:mod:`~symplane.annotate.matchers`), lifting matches to 3D
(:mod:`~symplane.annotate.lifting`) with dense depth (:mod:`~symplane.annotate.depth`,
:mod:`~symplane.annotate.depth_io`), one robust plane per pair
(:mod:`~symplane.annotate.candidates`), clustering into the scene's planes
(:func:`annotate_scene`), COLMAP input (:mod:`~symplane.annotate.colmap`) and exports
(:mod:`~symplane.annotate.export`). :func:`load_scene_images` turns a folder (a saved synthetic
scene, or photos with or without a COLMAP model) into the :class:`SceneImages` to annotate;
:func:`annotate_many` (:mod:`~symplane.annotate.batch`) annotates a folder of such scenes;
:func:`training_samples` (:mod:`~symplane.annotate.training`) turns an annotated scene into
the detector's training samples.

Importing this package imports neither OpenCV, pycolmap nor trimesh; they are loaded when used
(``pip install 'symplane[annotate,colmap]'``).
"""

from __future__ import annotations

from ._diagnosis import Diagnosis
from .batch import BatchRecord, SceneFolder, annotate_many, find_scenes, read_index
from .candidates import (
    CandidateSettings,
    ExecutorLike,
    PairCandidate,
    candidate_planes,
    extract_features,
)
from .colmap import load_scene_images
from .depth import DepthMaps, DepthRecord, DepthSettings, stereo_depth
from .depth_io import dense_depth, read_depth_folder, read_depth_map, write_depth_maps
from .labels import ImageLabels, frame_labels, image_labels
from .lifting import Lifted, lift, lift_depth, lift_sparse
from .matchers import FeatureMatcher, Features, Matcher, Matches, SiftMatcher
from .pairs import (
    ImagePair,
    SimilarityFn,
    covisibility_similarity,
    descriptor_similarity,
    select_pairs,
)
from .pipeline import PlaneAnnotation, SceneAnnotation, annotate_scene
from .scene import (
    IMAGE_SUFFIXES,
    AnnotationInputError,
    Frame,
    SceneImages,
    SparseGeometry,
    is_synthetic_folder,
    list_images,
    load_synthetic,
    read_image,
    scene_from_views,
)
from .training import training_samples

__all__ = [
    "IMAGE_SUFFIXES",
    "AnnotationInputError",
    "BatchRecord",
    "CandidateSettings",
    "DepthMaps",
    "DepthRecord",
    "DepthSettings",
    "Diagnosis",
    "ExecutorLike",
    "FeatureMatcher",
    "Features",
    "Frame",
    "ImageLabels",
    "ImagePair",
    "Lifted",
    "Matcher",
    "Matches",
    "PairCandidate",
    "PlaneAnnotation",
    "SceneAnnotation",
    "SceneFolder",
    "SceneImages",
    "SiftMatcher",
    "SimilarityFn",
    "SparseGeometry",
    "annotate_many",
    "annotate_scene",
    "candidate_planes",
    "covisibility_similarity",
    "dense_depth",
    "descriptor_similarity",
    "extract_features",
    "find_scenes",
    "frame_labels",
    "image_labels",
    "is_synthetic_folder",
    "lift",
    "lift_depth",
    "lift_sparse",
    "list_images",
    "load_scene_images",
    "load_synthetic",
    "read_depth_folder",
    "read_depth_map",
    "read_image",
    "read_index",
    "scene_from_views",
    "select_pairs",
    "stereo_depth",
    "training_samples",
    "write_depth_maps",
]
