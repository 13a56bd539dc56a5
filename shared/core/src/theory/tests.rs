//! Unit tests of the typed theory (filled below).
