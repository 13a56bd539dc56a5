//! `--nodes 1,3-5`: which nodes' lines the figures draw.

use std::collections::BTreeSet;

/// A set of node numbers (1-based), as `--nodes` gives it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NodeSet(BTreeSet<usize>);

/// What is wrong with a `--nodes` list (the message quotes the part that is wrong).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum NodesError {
    #[error("expected node numbers and ranges such as 1,3-5, got an empty list")]
    Empty,
    #[error("{part:?} is not a node number or a range A-B of node numbers (nodes count from 1)")]
    NotANumber { part: String },
    #[error("the range {part:?} runs backwards (write the smaller number first)")]
    Backwards { part: String },
    #[error("the range {part:?} holds more than {max} nodes")]
    TooWide { part: String, max: usize },
    #[error("node {node} is not in this run (its nodes are 1 … {n})")]
    NotInRun { node: usize, n: usize },
}

/// No run has more nodes than this; a wider range is a typo, not a selection.
const MAX_NODES: usize = 1_000_000;

impl NodeSet {
    pub fn contains(&self, node: usize) -> bool {
        self.0.contains(&node)
    }

    pub fn len(&self) -> usize {
        self.0.len()
    }

    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// Refuses a node the run does not have (`n` nodes, numbered 1 … n).
    pub fn check(&self, n: usize) -> Result<(), NodesError> {
        match self.0.iter().find(|&&k| k > n) {
            Some(&node) => Err(NodesError::NotInRun { node, n }),
            None => Ok(()),
        }
    }
}

/// `1,3-5`: runs of consecutive nodes as ranges.
impl std::fmt::Display for NodeSet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mut parts = Vec::new();
        let mut it = self.0.iter().copied().peekable();
        while let Some(a) = it.next() {
            let mut b = a;
            while it.peek() == Some(&(b + 1)) {
                b += 1;
                it.next();
            }
            parts.push(if a == b {
                a.to_string()
            } else {
                format!("{a}-{b}")
            });
        }
        f.write_str(&parts.join(","))
    }
}

impl std::str::FromStr for NodeSet {
    type Err = NodesError;

    fn from_str(s: &str) -> Result<Self, NodesError> {
        let number = |x: &str, part: &str| -> Result<usize, NodesError> {
            match x.trim().parse::<usize>() {
                Ok(k) if k >= 1 => Ok(k),
                _ => Err(NodesError::NotANumber { part: part.into() }),
            }
        };
        let mut set = BTreeSet::new();
        for part in s.split(',').map(str::trim) {
            if part.is_empty() {
                continue;
            }
            match part.split_once('-') {
                None => {
                    set.insert(number(part, part)?);
                }
                Some((a, b)) => {
                    let (a, b) = (number(a, part)?, number(b, part)?);
                    if b < a {
                        return Err(NodesError::Backwards { part: part.into() });
                    }
                    if b - a >= MAX_NODES {
                        return Err(NodesError::TooWide {
                            part: part.into(),
                            max: MAX_NODES,
                        });
                    }
                    set.extend(a..=b);
                }
            }
        }
        if set.is_empty() {
            return Err(NodesError::Empty);
        }
        Ok(Self(set))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_and_ranges_parse() {
        let s: NodeSet = "1,3-5, 9".parse().unwrap();
        assert_eq!(s.0.iter().copied().collect::<Vec<_>>(), [1, 3, 4, 5, 9]);
        assert!(s.contains(4) && !s.contains(2));
        assert_eq!(s.to_string(), "1,3-5,9");
        assert_eq!("7-7".parse::<NodeSet>().unwrap().len(), 1);
        assert!(s.check(9).is_ok());
        assert_eq!(s.check(8), Err(NodesError::NotInRun { node: 9, n: 8 }));
    }

    #[test]
    fn bad_lists_say_which_part_is_wrong() {
        for (bad, expected) in [
            ("", NodesError::Empty),
            (" , ", NodesError::Empty),
            ("0", NodesError::NotANumber { part: "0".into() }),
            ("1,x", NodesError::NotANumber { part: "x".into() }),
            ("3-", NodesError::NotANumber { part: "3-".into() }),
            ("-2", NodesError::NotANumber { part: "-2".into() }),
            ("5-3", NodesError::Backwards { part: "5-3".into() }),
            (
                "1-2-3",
                NodesError::NotANumber {
                    part: "1-2-3".into(),
                },
            ),
            (
                "1-99999999",
                NodesError::TooWide {
                    part: "1-99999999".into(),
                    max: MAX_NODES,
                },
            ),
        ] {
            assert_eq!(bad.parse::<NodeSet>(), Err(expected), "{bad:?}");
        }
    }
}
