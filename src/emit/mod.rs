//! Emitting plans: text, JSON, SVG.
