"""The data's own model-free reference, and the regions a viewer looks at: what the data can tell, where.

A fit is called visibly wrong only where it is worse than what the measurement itself can resolve
(docs/conventions.md section 5c, requirement 3). That resolution is measured by a reference that assumes no
model: each measured direction predicted, leave-one-out, from its ``NEIGHBOURS`` nearest measured directions
(inverse-distance weights), in two ways: among the views at the same incidence (scans only: outgoing vectors
in the incidence's frame, the azimuth folded by isotropy), and among all directions by Rusinkiewicz's
(theta_h, theta_d), where a highlight is narrow in theta_h alone and scattered directions are dense. Each
region's resolution floor is the p95 of the better of the two there. It holds the noise (of the sample and of
its neighbours' mean) and the curvature of the signal between the samples; a lobe narrower than the sampling
raises it where it lies, and nowhere else.

Regions (requirement 2): the highlight (within ``MIRROR_CONE`` of the mirror direction), grazing (view or
incidence beyond ``GRAZING`` degrees, the highlight excepted) and the rest, off-specular. Each is judged on its
own, so that a misfit confined to the highlight, a few percent of the solid angle, is not averaged away.

References:
    Rusinkiewicz (1998), "A new change of variables for efficient BRDF representation", EGWR: (theta_h, theta_d).
    Kavoosighafi et al. (2025), Computer Graphics Forum 44: data-driven references on MERL and RGL materials
        reach mean ΔE_ITP 4-7 where one GGX lobe reaches 18.
"""

from __future__ import annotations

import numpy as np

from .._data._measurements import unique_rows

NEIGHBOURS = 4
MIRROR_CONE = 10.0  # degrees from the mirror direction that count as the highlight
GRAZING = 70.0  # degrees of view or incidence beyond which a direction is grazing
HALF_SCALE = 3.0  # theta_h counts three times theta_d: lobes are narrower in the half vector than in theta_d
MIN_VIEWS = 8  # views per incidence, at the median, for the neighbours to be taken at the same incidence
REGIONS = ("highlight", "off-specular", "grazing")
REGION_WORDS = {"highlight": "near the mirror direction (the highlight)",
                "off-specular": "away from the highlight (the diffuse part)",
                "grazing": "at grazing view or incidence (theta > 70 deg)"}


def _frame(geometry: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Incident and outgoing unit vectors in the incidence's frame (phi_i = 0), the azimuth folded to [0, 180]."""
    ti, to = np.radians(geometry[:, 0]), np.radians(geometry[:, 2])
    dphi = np.radians(np.abs((geometry[:, 3] - geometry[:, 1] + 180.0) % 360.0 - 180.0))
    wi = np.stack([np.sin(ti), np.zeros_like(ti), np.cos(ti)], axis=1)
    wo = np.stack([np.sin(to) * np.cos(dphi), np.sin(to) * np.sin(dphi), np.cos(to)], axis=1)
    return wi, wo


def off_mirror(geometry: np.ndarray) -> np.ndarray:
    """The angle (degrees) between each view and the mirror direction of its incidence."""
    wi, wo = _frame(geometry)
    mirror = wi * np.array([-1.0, -1.0, 1.0])
    return np.degrees(np.arccos(np.clip(np.sum(mirror * wo, axis=1), -1.0, 1.0)))


def region_masks(geometry: np.ndarray) -> dict[str, np.ndarray]:
    """Each region's directions, as boolean masks over the rows of ``geometry`` (D, 4), in degrees."""
    highlight = off_mirror(geometry) <= MIRROR_CONE
    grazing = ~highlight & ((geometry[:, 2] > GRAZING) | (geometry[:, 0] > GRAZING))
    return {"highlight": highlight, "off-specular": ~highlight & ~grazing, "grazing": grazing}


def _half_difference(geometry: np.ndarray) -> np.ndarray:
    """(theta_h, theta_d) in radians, theta_h scaled by HALF_SCALE: Rusinkiewicz's coordinates without phi_d."""
    wi, wo = _frame(geometry)
    h = wi + wo
    h /= np.linalg.norm(h, axis=1, keepdims=True)
    theta_h = np.arccos(np.clip(h[:, 2], -1.0, 1.0))
    theta_d = np.arccos(np.clip(np.sum(wi * h, axis=1), -1.0, 1.0))
    return np.stack([HALF_SCALE * theta_h, theta_d], axis=1)


def _leave_one_out(values: np.ndarray, points: np.ndarray, groups: list[np.ndarray]) -> np.ndarray:
    from scipy.spatial import cKDTree

    out = np.array(values, dtype=float, copy=True)
    for members in groups:
        k = min(NEIGHBOURS, members.size - 1)
        if k < 1:
            continue
        distance, near = cKDTree(points[members]).query(points[members], k=k + 1)
        distance, near = distance[:, 1:], near[:, 1:]
        weight = 1.0 / (distance + 1e-3)
        weight /= weight.sum(axis=1, keepdims=True)
        out[members] = np.einsum("dk,dkc->dc", weight, values[members[near]])
    return out


def references(values: np.ndarray, geometry: np.ndarray) -> dict[str, np.ndarray]:
    """Leave-one-out references (D, C) of ``values`` (D, C) measured at ``geometry`` (D, 4), by name: each row
    predicted from its nearest neighbours' rows, not from itself. 'views' (scans only): the nearest views at the
    same incidence; 'half-difference': the nearest in (theta_h, theta_d), where a highlight is narrow in theta_h
    alone and scattered directions are dense. Rows without neighbours keep their own values."""
    out = {}
    key = np.round(geometry[:, :2], 2)
    incidence = unique_rows(key)[1]
    sizes = np.bincount(incidence)
    if np.median(sizes) >= MIN_VIEWS:
        _, wo = _frame(geometry)
        out["views"] = _leave_one_out(values, wo, [np.flatnonzero(incidence == g) for g in range(sizes.size)])
    out["half-difference"] = _leave_one_out(values, _half_difference(geometry), [np.arange(len(geometry))])
    return out
