//! MediaPipe's face mesh (468 points, 478 with the refined irises) → the 68 iBUG points.
//!
//! MediaPipe Face Mesh / Face Landmarker returns the vertices of its canonical
//! face mesh, with x and y normalised by the image width and height (so in
//! [0, 1] for points inside the image) and a relative depth z. Vertex `i` is
//! the same place on every face, so the iBUG 68 scheme is a choice of one
//! vertex per landmark: [`TO_IBUG`]. Indices 0–467 are the mesh; 468–477 are
//! the two irises the refined model adds, which no iBUG point uses, so the
//! table serves both sizes.
//!
//! # How the table was made
//! Each iBUG group is matched with the MediaPipe contour that traces the
//! same feature (the ordered contours below, taken from MediaPipe's own
//! `FACEMESH_*` connection lists), and each point takes the vertex at the
//! matching place along that contour. Where the place falls between two
//! vertices, or MediaPipe's contour is not where the iBUG convention draws
//! the feature, the candidates were compared on a real face — MediaPipe
//! 0.10.14's mesh of `examples/astronaut.png` against dlib's 68 points of the
//! same photo (`tests/data/mediapipe_478.json`, `examples/astronaut.json`) —
//! and left/right pairs were always chosen together, so that the table
//! commutes with the mirror maps ([`crate::scheme::MIRROR`] and
//! [`MIRROR_PAIRS`]). On that face the mapped points lie 3.3 % of the outer
//! inter-ocular distance from dlib's on average (eyes 2.0 %, mouth 2.9 %,
//! brows 3.9 %, jaw 4.0 %, nose 4.2 %) — a check of the table, not a
//! held-out benchmark: the choices were made looking at this face.
//!
//! | iBUG | MediaPipe | why |
//! |---|---|---|
//! | 0–16 jaw | 127, 93, 132, 58, 172, 150, 149, 148, **152**, 377, 378, 379, 397, 288, 361, 323, 356 | the lower face oval ([`FACE_OVAL`]) from the right temple (127) over the chin (152) to the left temple (356). iBUG spreads 9 points evenly along each half of the jaw, where the oval has 12 vertices (127 … 152); the three skipped are 234 (the widest point, between iBUG 0 and 1), 136 (between 4 and 5) and 176 (between 6 and 7), the picks nearest an even spread that fit dlib's jaw best |
//! | 17–21, 22–26 brows | 70, 63, 105, 66, 107 · 336, 296, 334, 293, 300 | the upper edges of MediaPipe's brows ([`RIGHT_BROW_UPPER`], [`LEFT_BROW_UPPER`]), outer end to inner (right) and inner to outer (left), five vertices each as iBUG has five points; the lower edges (46…55, 276…285) fit dlib worse pair for pair |
//! | 27–30 nose bridge | 168, 197, 5, **4** | the midline down the nose ([`NOSE_MIDLINE`]): 168 at the nasion between the eyes, the tip at 4 (1 is just below it, 19/94 on the columella), and 197 and 5 between them |
//! | 31–35 nose base | 75, 97, **2**, 326, 305 | subnasale 2 (the end of the nose midline); 97/326 on the nostril rim beside it; for the wings 75/305 — MediaPipe's alar-crease vertices 98/327 lie outside the nostril, where iBUG does not put 31/35 |
//! | 36–41 right eye | 33, 160, 158, 133, 153, 144 | corners 33 (outer) and 133 (inner); the lids ([`RIGHT_EYE_UPPER`], [`RIGHT_EYE_LOWER`]) have 7 vertices between the corners, iBUG two, at thirds: positions 3 and 5 of 8 |
//! | 42–47 left eye | 362, 385, 387, 263, 373, 380 | the mirror images: inner 362, outer 263, lids at the same positions |
//! | 48–59 outer lips | 61, 40, 37, **0**, 267, 270, 291, 321, 314, **17**, 84, 91 | corners 61/291, upper-lip top 0, lower-lip bottom 17 ([`LIPS_OUTER_UPPER`], [`LIPS_OUTER_LOWER`]); the cupid's-bow peaks 37/267; between corner and peak 40/270, between corner and bottom 91/321 and 84/314 (the pairs that fit dlib best) |
//! | 60–67 inner lips | 78, 82, **13**, 312, 308, 317, **14**, 87 | inner corners 78/308 and midline 13/14 ([`LIPS_INNER_UPPER`], [`LIPS_INNER_LOWER`]); 61/63 and 65/67 at the vertices next to the midline (82/312, 87/317), where iBUG's inner-lip points sit |
//!
//! Bold: midline vertices (their own mirror images, listed in [`MIDLINE`]).

use crate::LANDMARK_COUNT;

/// Points of MediaPipe's face mesh without the irises.
pub const MESH_POINTS: usize = 468;

/// Points of MediaPipe's refined face mesh (the mesh and 2 × 5 iris points).
pub const REFINED_MESH_POINTS: usize = 478;

/// `TO_IBUG[i]` is the MediaPipe vertex that gives iBUG landmark `i`
/// (see the module documentation for how each was chosen).
pub const TO_IBUG: [usize; LANDMARK_COUNT] = [
    // jaw 0–16
    127, 93, 132, 58, 172, 150, 149, 148, 152, 377, 378, 379, 397, 288, 361, 323, 356,
    // right brow 17–21, left brow 22–26
    70, 63, 105, 66, 107, 336, 296, 334, 293, 300, //
    // nose bridge 27–30, nose base 31–35
    168, 197, 5, 4, 75, 97, 2, 326, 305, //
    // right eye 36–41, left eye 42–47
    33, 160, 158, 133, 153, 144, 362, 385, 387, 263, 373, 380, //
    // outer lips 48–59
    61, 40, 37, 0, 267, 270, 291, 321, 314, 17, 84, 91, //
    // inner lips 60–67
    78, 82, 13, 312, 308, 317, 14, 87,
];

/// MediaPipe's silhouette, closed, from the top of the forehead (10) over the
/// subject's left side (image right), the chin (152) and back up the right.
pub const FACE_OVAL: [usize; 36] = [
    10, 338, 297, 332, 284, 251, 389, 356, 454, 323, 361, 288, 397, 365, 379, 378, 400, 377, 152,
    148, 176, 149, 150, 136, 172, 58, 132, 93, 234, 127, 162, 21, 54, 103, 67, 109,
];

/// Upper edge of the subject's right brow, outer end to inner.
pub const RIGHT_BROW_UPPER: [usize; 5] = [70, 63, 105, 66, 107];
/// Upper edge of the subject's left brow, outer end to inner.
pub const LEFT_BROW_UPPER: [usize; 5] = [300, 293, 334, 296, 336];
/// Upper lid of the subject's right eye, outer corner to inner.
pub const RIGHT_EYE_UPPER: [usize; 9] = [33, 246, 161, 160, 159, 158, 157, 173, 133];
/// Lower lid of the subject's right eye, outer corner to inner.
pub const RIGHT_EYE_LOWER: [usize; 9] = [33, 7, 163, 144, 145, 153, 154, 155, 133];
/// Upper lid of the subject's left eye, outer corner to inner.
pub const LEFT_EYE_UPPER: [usize; 9] = [263, 466, 388, 387, 386, 385, 384, 398, 362];
/// Lower lid of the subject's left eye, outer corner to inner.
pub const LEFT_EYE_LOWER: [usize; 9] = [263, 249, 390, 373, 374, 380, 381, 382, 362];
/// Outer edge of the upper lip, right mouth corner to left.
pub const LIPS_OUTER_UPPER: [usize; 11] = [61, 185, 40, 39, 37, 0, 267, 269, 270, 409, 291];
/// Outer edge of the lower lip, right mouth corner to left.
pub const LIPS_OUTER_LOWER: [usize; 11] = [61, 146, 91, 181, 84, 17, 314, 405, 321, 375, 291];
/// Inner edge of the upper lip, right inner corner to left.
pub const LIPS_INNER_UPPER: [usize; 11] = [78, 191, 80, 81, 82, 13, 312, 311, 310, 415, 308];
/// Inner edge of the lower lip, right inner corner to left.
pub const LIPS_INNER_LOWER: [usize; 11] = [78, 95, 88, 178, 87, 14, 317, 402, 318, 324, 308];
/// The midline of the nose, from between the eyes to the subnasale.
pub const NOSE_MIDLINE: [usize; 10] = [168, 6, 197, 195, 5, 4, 1, 19, 94, 2];

/// Vertices on the face's plane of symmetry (each its own mirror image).
pub const MIDLINE: [usize; 28] = [
    0, 1, 2, 4, 5, 6, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 94, 151, 152, 164, 168, 175,
    195, 197, 199, 200,
];

/// Left/right mirror pairs (subject's right, subject's left) of the mesh
/// vertices on the contours above and around the nose: the canonical mesh is
/// symmetric, and these pairs are each other's reflection (checked on a real
/// mesh by `tests/mediapipe.rs`).
pub const MIRROR_PAIRS: [(usize, usize); 69] = [
    (7, 249),
    (21, 251),
    (33, 263),
    (37, 267),
    (39, 269),
    (40, 270),
    (45, 275),
    (46, 276),
    (48, 278),
    (52, 282),
    (53, 283),
    (54, 284),
    (55, 285),
    (58, 288),
    (61, 291),
    (63, 293),
    (64, 294),
    (65, 295),
    (66, 296),
    (67, 297),
    (70, 300),
    (75, 305),
    (78, 308),
    (80, 310),
    (81, 311),
    (82, 312),
    (84, 314),
    (87, 317),
    (88, 318),
    (91, 321),
    (93, 323),
    (95, 324),
    (97, 326),
    (98, 327),
    (103, 332),
    (105, 334),
    (107, 336),
    (109, 338),
    (115, 344),
    (127, 356),
    (132, 361),
    (133, 362),
    (136, 365),
    (144, 373),
    (145, 374),
    (146, 375),
    (148, 377),
    (149, 378),
    (150, 379),
    (153, 380),
    (154, 381),
    (155, 382),
    (157, 384),
    (158, 385),
    (159, 386),
    (160, 387),
    (161, 388),
    (162, 389),
    (163, 390),
    (172, 397),
    (173, 398),
    (176, 400),
    (178, 402),
    (181, 405),
    (185, 409),
    (191, 415),
    (220, 440),
    (234, 454),
    (246, 466),
];

/// The mirror image of a vertex: itself on the [`MIDLINE`], its partner in
/// [`MIRROR_PAIRS`], `None` for vertices this module does not list.
#[must_use]
pub fn mirror(vertex: usize) -> Option<usize> {
    if MIDLINE.contains(&vertex) {
        return Some(vertex);
    }
    MIRROR_PAIRS.iter().find_map(|&(r, l)| {
        if r == vertex {
            Some(l)
        } else if l == vertex {
            Some(r)
        } else {
            None
        }
    })
}

/// Whether a point count is one of MediaPipe's meshes (468 or 478).
#[must_use]
pub const fn is_mesh(points: usize) -> bool {
    points == MESH_POINTS || points == REFINED_MESH_POINTS
}

/// The 68 iBUG points picked from a MediaPipe mesh (468 or 478 points, any
/// coordinate type).
///
/// # Panics
/// If `mesh` has fewer than [`MESH_POINTS`] points; see [`try_to_ibug`].
#[must_use]
pub fn to_ibug<T: Copy>(mesh: &[T]) -> [T; LANDMARK_COUNT] {
    match try_to_ibug(mesh) {
        Some(points) => points,
        None => panic!(
            "a MediaPipe face mesh has {MESH_POINTS} or {REFINED_MESH_POINTS} points, got {}",
            mesh.len()
        ),
    }
}

/// The 68 iBUG points picked from a MediaPipe mesh, or `None` when `mesh`
/// has fewer than [`MESH_POINTS`] points.
#[must_use]
pub fn try_to_ibug<T: Copy>(mesh: &[T]) -> Option<[T; LANDMARK_COUNT]> {
    if mesh.len() < MESH_POINTS {
        return None;
    }
    Some(TO_IBUG.map(|v| mesh[v]))
}
