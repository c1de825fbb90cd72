//! A canonical 68-point 3D mean face (kfm's own data, written by hand).
//!
//! Head frame of [`crate::TemplateDb`]: metres, origin near the head centre,
//! +y up, +z out of the face, +x towards the subject's left. The numbers
//! follow common adult proportions: outer eye corners 9.4 cm apart, inner
//! 3.4 cm, mouth 5.2 cm wide, jaw 14 cm wide at the ears, chin 11 cm below the
//! eye line; the jaw contour recedes in z towards the ears (3.2 cm at the ears
//! against 8.5 cm at the chin), the nose tip is the most forward point
//! (z = 11.9 cm) and the eyes sit 2 to 4 cm behind it. The table is exactly
//! mirror-symmetric under [`MIRROR`] (x ↦ −x).

use dlm::LANDMARK_COUNT;

/// The mean face, indexed by the 0-based iBUG 68-point scheme.
pub(crate) const MEAN_FACE: [[f64; 3]; LANDMARK_COUNT] = [
    // 0–16 jaw contour, from the subject's right ear to the left ear.
    [-0.0700, 0.0080, 0.0320],
    [-0.0690, -0.0050, 0.0351],
    [-0.0660, -0.0243, 0.0412],
    [-0.0610, -0.0454, 0.0490],
    [-0.0540, -0.0659, 0.0577],
    [-0.0450, -0.0840, 0.0666],
    [-0.0341, -0.0980, 0.0747],
    [-0.0205, -0.1069, 0.0813],
    [0.0000, -0.1100, 0.0850],
    [0.0205, -0.1069, 0.0813],
    [0.0341, -0.0980, 0.0747],
    [0.0450, -0.0840, 0.0666],
    [0.0540, -0.0659, 0.0577],
    [0.0610, -0.0454, 0.0490],
    [0.0660, -0.0243, 0.0412],
    [0.0690, -0.0050, 0.0351],
    [0.0700, 0.0080, 0.0320],
    // 17–21 right brow (outer to inner), 22–26 left brow (inner to outer).
    [-0.0580, 0.0300, 0.0660],
    [-0.0480, 0.0380, 0.0790],
    [-0.0360, 0.0410, 0.0880],
    [-0.0240, 0.0400, 0.0940],
    [-0.0120, 0.0360, 0.0980],
    [0.0120, 0.0360, 0.0980],
    [0.0240, 0.0400, 0.0940],
    [0.0360, 0.0410, 0.0880],
    [0.0480, 0.0380, 0.0790],
    [0.0580, 0.0300, 0.0660],
    // 27–30 nose bridge, nasion to tip.
    [0.0000, 0.0140, 0.0970],
    [0.0000, 0.0000, 0.1040],
    [0.0000, -0.0140, 0.1110],
    [0.0000, -0.0280, 0.1190],
    // 31–35 nostrils and subnasale, right to left.
    [-0.0160, -0.0380, 0.0960],
    [-0.0080, -0.0400, 0.1010],
    [0.0000, -0.0410, 0.1040],
    [0.0080, -0.0400, 0.1010],
    [0.0160, -0.0380, 0.0960],
    // 36–41 right eye: outer corner, upper lid, inner corner, lower lid.
    [-0.0470, 0.0100, 0.0750],
    [-0.0390, 0.0160, 0.0830],
    [-0.0270, 0.0160, 0.0860],
    [-0.0170, 0.0100, 0.0860],
    [-0.0270, 0.0050, 0.0850],
    [-0.0390, 0.0050, 0.0820],
    // 42–47 left eye: inner corner, upper lid, outer corner, lower lid.
    [0.0170, 0.0100, 0.0860],
    [0.0270, 0.0160, 0.0860],
    [0.0390, 0.0160, 0.0830],
    [0.0470, 0.0100, 0.0750],
    [0.0390, 0.0050, 0.0820],
    [0.0270, 0.0050, 0.0850],
    // 48–59 outer lips: right corner, upper lip to the left corner, lower lip back.
    [-0.0260, -0.0620, 0.0860],
    [-0.0160, -0.0550, 0.0970],
    [-0.0070, -0.0510, 0.1030],
    [0.0000, -0.0520, 0.1050],
    [0.0070, -0.0510, 0.1030],
    [0.0160, -0.0550, 0.0970],
    [0.0260, -0.0620, 0.0860],
    [0.0160, -0.0710, 0.0960],
    [0.0070, -0.0750, 0.1010],
    [0.0000, -0.0760, 0.1020],
    [-0.0070, -0.0750, 0.1010],
    [-0.0160, -0.0710, 0.0960],
    // 60–67 inner lips: right corner, upper, left corner, lower.
    [-0.0210, -0.0620, 0.0880],
    [-0.0080, -0.0590, 0.0990],
    [0.0000, -0.0590, 0.1010],
    [0.0080, -0.0590, 0.0990],
    [0.0210, -0.0620, 0.0880],
    [0.0080, -0.0650, 0.0980],
    [0.0000, -0.0650, 0.1000],
    [-0.0080, -0.0650, 0.0980],
];

/// The iBUG left/right mirror map: landmark `k` of a face is landmark
/// `MIRROR[k]` of the face mirrored in x (midline landmarks map to themselves).
pub const MIRROR: [usize; LANDMARK_COUNT] = [
    16, 15, 14, 13, 12, 11, 10, 9, 8, 7, 6, 5, 4, 3, 2, 1, 0, // jaw
    26, 25, 24, 23, 22, 21, 20, 19, 18, 17, // brows
    27, 28, 29, 30, // nose bridge
    35, 34, 33, 32, 31, // nostrils
    45, 44, 43, 42, 47, 46, // right eye ↔ left eye
    39, 38, 37, 36, 41, 40, //
    54, 53, 52, 51, 50, 49, 48, 59, 58, 57, 56, 55, // outer lips
    64, 63, 62, 61, 60, 67, 66, 65, // inner lips
];
