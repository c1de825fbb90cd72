//! The iBUG 68-point landmark scheme (300-W / Multi-PIE markup), 0-based.
//!
//! | indices | group |
//! |---|---|
//! | 0–16 | jaw contour, from the subject's right ear (image left) over the chin (8) to the left ear |
//! | 17–21 | the subject's right eyebrow, outer (17) to inner (21) |
//! | 22–26 | the subject's left eyebrow, inner (22) to outer (26) |
//! | 27–30 | nose bridge, top (27) to nose tip (30) |
//! | 31–35 | lower nose, the subject's right wing (31) over the subnasale (33) to the left wing (35) |
//! | 36–41 | the subject's right eye, outer corner (36), clockwise in the image |
//! | 42–47 | the subject's left eye, inner corner (42), clockwise in the image |
//! | 48–59 | outer lips, right corner (48), upper lip, left corner (54), lower lip |
//! | 60–67 | inner lips, right corner (60), upper lip, left corner (64), lower lip |
//!
//! **Sides are the subject's**: "right" is the subject's right, which is the
//! *image's left* for a face looking at the camera. This is the convention of
//! the 300-W annotations (point 36, the first eye point, is the outer corner of
//! the eye on the image's left) and of [`crate`]'s constants
//! [`OUTER_EYE_RIGHT`] = 36 and [`OUTER_EYE_LEFT`] = 45.
//!
//! [`MIRROR`] maps every point to its left/right partner (the point that a
//! horizontal flip of the image relabels it as); points on the facial midline
//! ([`MIDLINE`]) are their own partners.

use crate::LANDMARK_COUNT;
use std::fmt;
use std::ops::Range;

/// A semantic group of the 68-point scheme; sides are the subject's (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Group {
    /// 0–16, the jaw contour.
    Jaw,
    /// 17–21, the subject's right eyebrow (image left).
    RightBrow,
    /// 22–26, the subject's left eyebrow (image right).
    LeftBrow,
    /// 27–30, the nose bridge down to the nose tip.
    NoseBridge,
    /// 31–35, the lower nose (wings and nostrils).
    LowerNose,
    /// 36–41, the subject's right eye (image left).
    RightEye,
    /// 42–47, the subject's left eye (image right).
    LeftEye,
    /// 48–59, the outer lip contour.
    OuterLips,
    /// 60–67, the inner lip contour.
    InnerLips,
}

impl Group {
    /// All groups in index order.
    pub const ALL: [Group; 9] = [
        Group::Jaw,
        Group::RightBrow,
        Group::LeftBrow,
        Group::NoseBridge,
        Group::LowerNose,
        Group::RightEye,
        Group::LeftEye,
        Group::OuterLips,
        Group::InnerLips,
    ];

    /// The indices of the group's points, a contiguous range.
    #[must_use]
    pub const fn range(self) -> Range<usize> {
        match self {
            Group::Jaw => 0..17,
            Group::RightBrow => 17..22,
            Group::LeftBrow => 22..27,
            Group::NoseBridge => 27..31,
            Group::LowerNose => 31..36,
            Group::RightEye => 36..42,
            Group::LeftEye => 42..48,
            Group::OuterLips => 48..60,
            Group::InnerLips => 60..68,
        }
    }

    /// The group's mirror image: right and left swap, the others are their own mirror.
    #[must_use]
    pub const fn mirror(self) -> Group {
        match self {
            Group::RightBrow => Group::LeftBrow,
            Group::LeftBrow => Group::RightBrow,
            Group::RightEye => Group::LeftEye,
            Group::LeftEye => Group::RightEye,
            g => g,
        }
    }

    /// The group's name in snake case, e.g. `"right_brow"`.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Group::Jaw => "jaw",
            Group::RightBrow => "right_brow",
            Group::LeftBrow => "left_brow",
            Group::NoseBridge => "nose_bridge",
            Group::LowerNose => "lower_nose",
            Group::RightEye => "right_eye",
            Group::LeftEye => "left_eye",
            Group::OuterLips => "outer_lips",
            Group::InnerLips => "inner_lips",
        }
    }
}

impl fmt::Display for Group {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The group of landmark `i`.
///
/// # Panics
/// When `i >= 68`; see [`try_group`].
#[must_use]
pub const fn group(i: usize) -> Group {
    match try_group(i) {
        Some(g) => g,
        None => panic!("group: landmark index out of range (the scheme has 68 points)"),
    }
}

/// The group of landmark `i`, or `None` when `i >= 68`.
#[must_use]
pub const fn try_group(i: usize) -> Option<Group> {
    Some(match i {
        0..17 => Group::Jaw,
        17..22 => Group::RightBrow,
        22..27 => Group::LeftBrow,
        27..31 => Group::NoseBridge,
        31..36 => Group::LowerNose,
        36..42 => Group::RightEye,
        42..48 => Group::LeftEye,
        48..60 => Group::OuterLips,
        60..68 => Group::InnerLips,
        _ => return None,
    })
}

/// The chin, the lowest jaw point.
pub const CHIN: usize = 8;
/// The top of the nose bridge, between the eyes (P1 of the paper's nose frame).
pub const NOSE_BRIDGE_TOP: usize = 27;
/// The nose tip: the paper's benchmark B (Eq. 11) and P2 of its nose frame.
pub const NOSE_TIP: usize = 30;
/// The outer end of the subject's right nose wing (N1 of the paper's 3D nose frame).
pub const NOSE_WING_RIGHT: usize = 31;
/// The subnasale, below the nose tip between the nostrils.
pub const SUBNASALE: usize = 33;
/// The outer end of the subject's left nose wing (N2 of the paper's 3D nose frame).
pub const NOSE_WING_LEFT: usize = 35;
/// The outer corner of the subject's right eye (image left); with
/// [`OUTER_EYE_LEFT`] the 300-W inter-ocular normalisation.
pub const OUTER_EYE_RIGHT: usize = 36;
/// The inner corner of the subject's right eye.
pub const INNER_EYE_RIGHT: usize = 39;
/// The inner corner of the subject's left eye.
pub const INNER_EYE_LEFT: usize = 42;
/// The outer corner of the subject's left eye (image right).
pub const OUTER_EYE_LEFT: usize = 45;
/// The subject's right mouth corner (outer contour).
pub const MOUTH_RIGHT: usize = 48;
/// The top of the upper lip (outer contour).
pub const UPPER_LIP_TOP: usize = 51;
/// The subject's left mouth corner (outer contour).
pub const MOUTH_LEFT: usize = 54;
/// The bottom of the lower lip (outer contour).
pub const LOWER_LIP_BOTTOM: usize = 57;

/// The points on the facial midline, their own mirror partners.
pub const MIDLINE: &[usize] = &[8, 27, 28, 29, 30, 33, 51, 57, 62, 66];

/// Left/right mirror partner of every point (an involution; midline points map to themselves).
pub const MIRROR: [usize; LANDMARK_COUNT] = [
    // jaw 0–16
    16, 15, 14, 13, 12, 11, 10, 9, 8, 7, 6, 5, 4, 3, 2, 1, 0, //
    // brows 17–26
    26, 25, 24, 23, 22, 21, 20, 19, 18, 17, //
    // nose bridge 27–30
    27, 28, 29, 30, //
    // lower nose 31–35
    35, 34, 33, 32, 31, //
    // eyes 36–47
    45, 44, 43, 42, 47, 46, 39, 38, 37, 36, 41, 40, //
    // outer lips 48–59
    54, 53, 52, 51, 50, 49, 48, 59, 58, 57, 56, 55, //
    // inner lips 60–67
    64, 63, 62, 61, 60, 67, 66, 65,
];

/// A name for every point, snake case, sides the subject's. The name of
/// `MIRROR[i]` is the name of `i` with `right` and `left` swapped.
pub const NAMES: [&str; LANDMARK_COUNT] = [
    "jaw_right_1",
    "jaw_right_2",
    "jaw_right_3",
    "jaw_right_4",
    "jaw_right_5",
    "jaw_right_6",
    "jaw_right_7",
    "jaw_right_8",
    "chin",
    "jaw_left_8",
    "jaw_left_7",
    "jaw_left_6",
    "jaw_left_5",
    "jaw_left_4",
    "jaw_left_3",
    "jaw_left_2",
    "jaw_left_1",
    "right_brow_outer",
    "right_brow_2",
    "right_brow_middle",
    "right_brow_4",
    "right_brow_inner",
    "left_brow_inner",
    "left_brow_4",
    "left_brow_middle",
    "left_brow_2",
    "left_brow_outer",
    "nose_bridge_top",
    "nose_bridge_2",
    "nose_bridge_3",
    "nose_tip",
    "nose_wing_right",
    "nostril_right",
    "subnasale",
    "nostril_left",
    "nose_wing_left",
    "right_eye_outer",
    "right_eye_upper_outer",
    "right_eye_upper_inner",
    "right_eye_inner",
    "right_eye_lower_inner",
    "right_eye_lower_outer",
    "left_eye_inner",
    "left_eye_upper_inner",
    "left_eye_upper_outer",
    "left_eye_outer",
    "left_eye_lower_outer",
    "left_eye_lower_inner",
    "mouth_right",
    "upper_lip_outer_right_2",
    "upper_lip_outer_right_1",
    "upper_lip_top",
    "upper_lip_outer_left_1",
    "upper_lip_outer_left_2",
    "mouth_left",
    "lower_lip_outer_left_2",
    "lower_lip_outer_left_1",
    "lower_lip_bottom",
    "lower_lip_outer_right_1",
    "lower_lip_outer_right_2",
    "mouth_inner_right",
    "upper_lip_inner_right",
    "upper_lip_inner_middle",
    "upper_lip_inner_left",
    "mouth_inner_left",
    "lower_lip_inner_left",
    "lower_lip_inner_middle",
    "lower_lip_inner_right",
];

/// The index of the point called `name` (see [`NAMES`]), if any.
#[must_use]
pub fn index_of(name: &str) -> Option<usize> {
    NAMES.iter().position(|n| *n == name)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn swap_sides(name: &str) -> String {
        name.replace("right", "\u{0}")
            .replace("left", "right")
            .replace('\u{0}', "left")
    }

    #[test]
    fn mirror_is_an_involution_that_swaps_names_and_groups() {
        for i in 0..LANDMARK_COUNT {
            let m = MIRROR[i];
            assert_eq!(MIRROR[m], i, "point {i}");
            assert_eq!(NAMES[m], swap_sides(NAMES[i]), "point {i}");
            assert_eq!(group(m), group(i).mirror(), "point {i}");
        }
    }

    #[test]
    fn midline_is_exactly_the_fixed_points_of_mirror() {
        let fixed: Vec<usize> = (0..LANDMARK_COUNT).filter(|&i| MIRROR[i] == i).collect();
        assert_eq!(fixed, MIDLINE);
        for &i in MIDLINE {
            assert!(
                !NAMES[i].contains("right") && !NAMES[i].contains("left"),
                "{}",
                NAMES[i]
            );
        }
    }

    #[test]
    fn groups_tile_the_scheme_in_order() {
        let mut next = 0;
        for g in Group::ALL {
            let r = g.range();
            assert_eq!(r.start, next, "{g}");
            for i in r.clone() {
                assert_eq!(group(i), g);
            }
            next = r.end;
        }
        assert_eq!(next, LANDMARK_COUNT);
        assert_eq!(try_group(LANDMARK_COUNT), None);
    }

    #[test]
    fn names_are_unique_and_constants_agree() {
        for (i, n) in NAMES.iter().enumerate() {
            assert_eq!(index_of(n), Some(i), "{n}");
        }
        assert_eq!(NAMES[NOSE_TIP], "nose_tip");
        assert_eq!(NAMES[NOSE_BRIDGE_TOP], "nose_bridge_top");
        assert_eq!(NAMES[OUTER_EYE_RIGHT], "right_eye_outer");
        assert_eq!(NAMES[OUTER_EYE_LEFT], "left_eye_outer");
        assert_eq!(NAMES[INNER_EYE_RIGHT], "right_eye_inner");
        assert_eq!(NAMES[INNER_EYE_LEFT], "left_eye_inner");
        assert_eq!(NAMES[NOSE_WING_RIGHT], "nose_wing_right");
        assert_eq!(NAMES[NOSE_WING_LEFT], "nose_wing_left");
        assert_eq!(NAMES[CHIN], "chin");
        assert_eq!(NAMES[SUBNASALE], "subnasale");
        assert_eq!(NAMES[MOUTH_RIGHT], "mouth_right");
        assert_eq!(NAMES[MOUTH_LEFT], "mouth_left");
        assert_eq!(NAMES[UPPER_LIP_TOP], "upper_lip_top");
        assert_eq!(NAMES[LOWER_LIP_BOTTOM], "lower_lip_bottom");
        assert_eq!(MIRROR[OUTER_EYE_RIGHT], OUTER_EYE_LEFT);
        assert_eq!(MIRROR[NOSE_WING_RIGHT], NOSE_WING_LEFT);
        assert_eq!(MIRROR[MOUTH_RIGHT], MOUTH_LEFT);
    }
}
