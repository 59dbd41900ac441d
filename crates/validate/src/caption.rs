//! Grasp captions with the paper's template (DexVLG §4.4): "Grasp the {part} of the {object}
//! object, with contacts on {fingers}".

use crate::hand_spec::Finger;

/// Joins words as English does: `a`, `a and b`, `a, b and c`.
pub fn english_list(words: &[&str]) -> String {
    match words {
        [] => String::new(),
        [one] => (*one).to_owned(),
        [init @ .., last] => format!("{} and {last}", init.join(", ")),
    }
}

/// The caption of a grasp of `part` of an `object`, with `fingers` in contact (any order: they
/// are put in thumb → little → palm order). Underscores in names read as spaces. Without any
/// contact the clause "with contacts on …" is left out.
pub fn caption(part: &str, object: &str, fingers: &[Finger]) -> String {
    let mut sorted = fingers.to_vec();
    sorted.sort_unstable();
    sorted.dedup();
    let names: Vec<&str> = sorted.iter().map(|f| f.as_str()).collect();
    let part = part.replace('_', " ");
    let object = object.replace('_', " ");
    if names.is_empty() {
        format!("Grasp the {part} of the {object} object")
    } else {
        format!(
            "Grasp the {part} of the {object} object, with contacts on {}",
            english_list(&names)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_read_as_english() {
        assert_eq!(english_list(&["thumb"]), "thumb");
        assert_eq!(english_list(&["thumb", "index"]), "thumb and index");
        assert_eq!(english_list(&["thumb", "index", "middle"]), "thumb, index and middle");
    }

    #[test]
    fn caption_follows_the_template_in_finger_order() {
        let fingers = [Finger::Palm, Finger::Middle, Finger::Thumb, Finger::Index];
        assert_eq!(
            caption("handle", "mug", &fingers),
            "Grasp the handle of the mug object, with contacts on thumb, index, middle and palm"
        );
        assert_eq!(
            caption("cap_top", "water_bottle", &[Finger::Thumb, Finger::Index]),
            "Grasp the cap top of the water bottle object, with contacts on thumb and index"
        );
        assert_eq!(caption("lid", "pot", &[]), "Grasp the lid of the pot object");
    }
}
