//! Errors of [`super::parse`]: every one names a file position, a dotted field path and
//! what was expected, so a user can fix the file without reading code.

use super::spec::Location;
use std::ops::Range;

/// Why a topology text was rejected.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{location}: {field}: {message}")]
pub struct TopologyError {
    /// Where the offending value (or the table lacking a key) starts.
    pub location: Location,
    /// Dotted path such as `node[3].exosystem.w0` or `graph.edges[2].weight`.
    pub field: String,
    /// What is wrong and what was expected.
    pub message: String,
}

/// Byte offsets → 1-based line/column (columns count characters, as editors do).
pub(crate) struct LineIndex<'a> {
    file: &'a str,
    source: &'a str,
    line_starts: Vec<usize>,
}

impl<'a> LineIndex<'a> {
    pub(crate) fn new(source: &'a str, file: &'a str) -> Self {
        let mut line_starts = vec![0];
        line_starts.extend(source.match_indices('\n').map(|(k, _)| k + 1));
        Self {
            file,
            source,
            line_starts,
        }
    }

    /// The text the offsets index.
    pub(crate) fn source(&self) -> &'a str {
        self.source
    }

    /// Location of byte `offset`, clamped into the text (never panics).
    pub(crate) fn location(&self, offset: usize) -> Location {
        let mut offset = offset.min(self.source.len());
        while !self.source.is_char_boundary(offset) {
            offset -= 1;
        }
        let line = self.line_starts.partition_point(|&s| s <= offset);
        let start = self.line_starts[line - 1];
        let column = self.source[start..offset].chars().count() + 1;
        Location {
            file: self.file.to_string(),
            line,
            column,
        }
    }

    pub(crate) fn error(
        &self,
        span: &Range<usize>,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> TopologyError {
        TopologyError {
            location: self.location(span.start),
            field: field.into(),
            message: message.into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_and_columns_are_one_based() {
        let ix = LineIndex::new("ab\ncé d\n", "f.toml");
        let at = |k| {
            let l = ix.location(k);
            (l.line, l.column)
        };
        assert_eq!(at(0), (1, 1));
        assert_eq!(at(1), (1, 2));
        assert_eq!(at(3), (2, 1));
        // 'é' is two bytes: the space after it is column 3; inside it clamps back.
        assert_eq!(at(6), (2, 3));
        assert_eq!(at(5), (2, 2));
        assert_eq!(at(9), (3, 1));
        assert_eq!(at(1000), (3, 1));
    }

    #[test]
    fn display_is_file_line_column_field_message() {
        let ix = LineIndex::new("x\ny = 1\n", "t.toml");
        let e = ix.error(&(6..7), "y", "expected a string, found 1");
        assert_eq!(e.to_string(), "t.toml:2:5: y: expected a string, found 1");
    }
}
