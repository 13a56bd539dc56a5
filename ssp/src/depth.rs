//! The nesting check before parsing: roxmltree parses recursively, so a document nested
//! 100,000 levels deep would overflow the stack before any check on the parsed tree ran.
//! A scan of the markup like the FMU description reader's (comments, CDATA, processing
//! instructions and declarations skipped, quoted attribute values not looked into), which
//! also keeps the open elements' names, so the refusal says where.

/// The open elements' names and the line and column (1-based) of the first element that
/// nests deeper than `limit`, if one does. Malformed text is left to the parser.
pub(crate) fn deeper_than(text: &str, limit: usize) -> Option<(Vec<&str>, u32, u32)> {
    let b = text.as_bytes();
    let skip_to = |from: usize, end: &[u8]| -> usize {
        b.get(from..)
            .and_then(|rest| rest.windows(end.len()).position(|w| w == end))
            .map_or(b.len(), |p| from + p + end.len())
    };
    let mut open: Vec<&str> = Vec::new();
    let mut i = 0;
    while let Some(p) = b
        .get(i..)
        .and_then(|rest| rest.iter().position(|&c| c == b'<'))
    {
        i += p;
        let rest = &b[i..];
        if rest.starts_with(b"<!--") {
            i = skip_to(i + 4, b"-->");
        } else if rest.starts_with(b"<![CDATA[") {
            i = skip_to(i + 9, b"]]>");
        } else if rest.starts_with(b"<?") {
            i = skip_to(i + 2, b"?>");
        } else if rest.starts_with(b"</") {
            open.pop();
            i = skip_to(i + 2, b">");
        } else if rest.starts_with(b"<!") {
            i = skip_to(i + 2, b">");
        } else {
            let name_end = rest[1..]
                .iter()
                .position(|c| c.is_ascii_whitespace() || *c == b'>' || *c == b'/')
                .map_or(rest.len(), |n| n + 1);
            let name = text.get(i + 1..i + name_end).unwrap_or("?");
            let mut j = i + 1;
            let mut quote = None;
            while j < b.len() {
                match (quote, b[j]) {
                    (None, b'"' | b'\'') => quote = Some(b[j]),
                    (Some(q), c) if c == q => quote = None,
                    (None, b'>') => break,
                    _ => {}
                }
                j += 1;
            }
            if b.get(j.wrapping_sub(1)) != Some(&b'/') {
                open.push(name);
                if open.len() > limit {
                    let before = &text[..i];
                    let line = 1 + before.matches('\n').count();
                    let column = 1 + before
                        .rfind('\n')
                        .map_or(before.chars().count(), |n| before[n + 1..].chars().count());
                    return Some((open, line as u32, column as u32));
                }
            }
            i = j + 1;
        }
        if i >= b.len() {
            break;
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_elements_not_comments_or_self_closing_tags() {
        let text = "<a>\n <!-- <b><b><b> -->\n <c x='<d>'/><e><f>";
        let (open, line, column) = deeper_than(text, 2).unwrap();
        assert_eq!((open, line, column), (vec!["a", "e", "f"], 3, 17));
        assert_eq!(deeper_than(text, 3), None);
        assert_eq!(deeper_than("<a><b/></a><c><d></d></c>", 2), None);
    }
}
