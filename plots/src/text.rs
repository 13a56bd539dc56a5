//! Text as a figure shows it: indices as Unicode subscripts (`yᵢ`, `d₃`), powers of ten as
//! `10⁻³`, and titles wrapped at word boundaries to the width they get.
//!
//! Labels are written in the figures with `_` before an index (`y_i`, `R_3 ξ_3`) and turned
//! into subscripts here, so the figure code reads like the equations and one function knows
//! which letters Unicode can lower. Unicode has no subscript `g`, so edge indices are drawn
//! as `ₑ` (for "edge"); the legends name the edge in full (`edge 3`).

/// `c` as a Unicode subscript, when there is one.
fn subscript(c: char) -> Option<char> {
    Some(match c {
        '0'..='9' => char::from_u32(0x2080 + (c as u32 - '0' as u32))?,
        'i' => 'ᵢ',
        'j' => 'ⱼ',
        'k' => 'ₖ',
        'e' | 'g' => 'ₑ',
        'n' => 'ₙ',
        ',' => ',',
        _ => return None,
    })
}

/// `y_i` → `yᵢ`, `x_i,1` → `xᵢ,₁`, `d_12` → `d₁₂`: every `_` followed by characters that
/// have subscripts is replaced by them; any other `_` stays as written.
pub fn subscripts(label: &str) -> String {
    let mut out = String::with_capacity(label.len());
    let mut chars = label.chars().peekable();
    while let Some(c) = chars.next() {
        if c != '_' {
            out.push(c);
            continue;
        }
        // The longest run of characters with subscripts; it is an index only when no
        // letter or digit follows (`sync_error` keeps its underscore).
        let rest: String = chars.clone().collect();
        let mut lowered = String::new();
        let mut taken = 0;
        for n in rest.chars() {
            match subscript(n) {
                // A comma only continues a subscript when an index precedes it (`x_i,1`).
                Some(s) if n != ',' || !lowered.is_empty() => {
                    lowered.push(s);
                    taken += 1;
                }
                _ => break,
            }
        }
        // A trailing comma belongs to the text (`v_g, ϱ_g`).
        if lowered.ends_with(',') {
            lowered.pop();
            taken -= 1;
        }
        let next = rest.chars().nth(taken);
        if lowered.is_empty() || next.is_some_and(char::is_alphanumeric) {
            out.push('_');
            continue;
        }
        out.push_str(&lowered);
        for _ in 0..taken {
            chars.next();
        }
    }
    out
}

fn superscript(s: &str) -> String {
    s.chars()
        .map(|c| match c {
            '-' => '⁻',
            '+' => '⁺',
            '0' => '⁰',
            '1' => '¹',
            '2' => '²',
            '3' => '³',
            d @ '4'..='9' => char::from_u32(0x2074 + (d as u32 - '4' as u32)).unwrap_or(d),
            c => c,
        })
        .collect()
}

/// A power of ten as `10⁻³`, any other positive value as `2·10⁻³` (log-axis ticks and
/// reference lines).
pub fn power_of_ten(v: f64) -> String {
    if !(v.is_finite() && v > 0.0) {
        return format!("{v}");
    }
    let e = v.log10().floor() as i32;
    let mut m = v / 10f64.powi(e);
    let mut e = e;
    // `log10` of 1000 may round to 2.9999…: a mantissa of 10 is the next power.
    if m >= 9.9995 {
        m /= 10.0;
        e += 1;
    }
    let power = format!("10{}", superscript(&e.to_string()));
    if (m - 1.0).abs() < 5e-4 {
        power
    } else {
        let m = format!("{m:.2}");
        let m = m.trim_end_matches('0').trim_end_matches('.');
        format!("{m}·{power}")
    }
}

/// `text` broken into lines at spaces so that `width(line) ≤ max` for each (a word longer
/// than `max` gets a line of its own; words are never cut).
pub fn wrap(text: &str, max: u32, width: impl Fn(&str) -> u32) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    let mut current = String::new();
    for word in text.split(' ').filter(|w| !w.is_empty()) {
        let candidate = if current.is_empty() {
            word.to_string()
        } else {
            format!("{current} {word}")
        };
        if current.is_empty() || width(&candidate) <= max {
            current = candidate;
        } else {
            lines.push(std::mem::replace(&mut current, word.to_string()));
        }
    }
    if !current.is_empty() || lines.is_empty() {
        lines.push(current);
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn indices_become_subscripts() {
        assert_eq!(subscripts("y_i − ȳ"), "yᵢ − ȳ");
        assert_eq!(subscripts("x_i,1"), "xᵢ,₁");
        assert_eq!(subscripts("R_12 ξ_12 (estimate)"), "R₁₂ ξ₁₂ (estimate)");
        assert_eq!(subscripts("v_g, ϱ_g"), "vₑ, ϱₑ");
        // An underscore without an index stays, and a comma alone is no index.
        assert_eq!(subscripts("gain_final_x"), "gain_final_x");
        assert_eq!(subscripts("a_,b"), "a_,b");
        assert_eq!(subscripts("sync_error_final"), "sync_error_final");
        assert_eq!(subscripts("d_3 (node 3)"), "d₃ (node 3)");
    }

    #[test]
    fn powers_of_ten_have_superscript_exponents() {
        assert_eq!(power_of_ten(1e-3), "10⁻³");
        assert_eq!(power_of_ten(1000.0), "10³");
        assert_eq!(power_of_ten(1.0), "10⁰");
        assert_eq!(power_of_ten(2e-6), "2·10⁻⁶");
        assert_eq!(power_of_ten(1e-16), "10⁻¹⁶");
        assert_eq!(power_of_ten(2.5e7), "2.5·10⁷");
    }

    #[test]
    fn wrapping_breaks_at_spaces_only() {
        let w = |s: &str| s.chars().count() as u32;
        assert_eq!(
            wrap("disturbances d_i and estimates", 16, w),
            ["disturbances d_i", "and estimates"]
        );
        assert_eq!(
            wrap("averyveryverylongword x", 5, w),
            ["averyveryverylongword", "x"]
        );
        assert_eq!(wrap("short", 80, w), ["short"]);
        for line in wrap("a b c d e f g h i j k l m n o p", 7, w) {
            assert!(w(&line) <= 7, "{line}");
        }
    }
}
