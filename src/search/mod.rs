//! Product (Def. 10) and search for accepting lasso runs (SEMANTICS §8).
