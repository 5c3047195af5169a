use super::*;

#[test]
fn recovery_reports_one_error_per_broken_item() {
    let src = "let a = 3\nlet b = ;\nworkspace { bounds = [0, 1] x [0, 1]; hex_side = 1; }\nagent c { start = (0, 0) }\n";
    let (file, diags) = parse(src);
    let codes: Vec<&str> = diags.iter().map(|d| d.code).collect();
    assert_eq!(codes, ["E0001", "E0001", "E0001"], "{diags:#?}");
    assert_eq!(file.items.len(), 1, "the workspace parsed");
    assert!(
        diags[0].message.contains("after the value of `a`"),
        "{}",
        diags[0].message
    );
}

#[test]
fn keywords_are_not_names_and_unknown_items_are_named() {
    let (_, d) = parse("region agent = cells (0, 0);");
    assert_eq!(d[0].code, "E0006");
    let (_, d) = parse("worksapce { }");
    assert_eq!(d[0].code, "E0007");
    assert_eq!(d[0].help.as_deref(), Some("did you mean `workspace`?"));
}

#[test]
fn expressions_parse_with_the_documented_precedence() {
    let (file, d) = parse("let a = -2^2 * 3 + 1;");
    assert!(d.is_empty(), "{d:?}");
    let crate::ast::Item::Let(l) = &file.items[0] else {
        panic!()
    };
    // ((-(2^2)) * 3) + 1
    use crate::ast::{BinOp, ExprKind};
    let ExprKind::Bin(BinOp::Add, lhs, _) = &l.value.kind else {
        panic!("{:?}", l.value)
    };
    let ExprKind::Bin(BinOp::Mul, neg, _) = &lhs.kind else {
        panic!("{lhs:?}")
    };
    let ExprKind::Neg(pow) = &neg.kind else {
        panic!("{neg:?}")
    };
    assert!(matches!(pow.kind, ExprKind::Bin(BinOp::Pow, _, _)));
}

#[test]
fn the_grammar_and_the_keyword_list_agree() {
    for kw in errors::KEYWORDS {
        let (_, d) = parse(&format!("let {kw} = 1;"));
        assert_eq!(d.first().map(|d| d.code), Some("E0006"), "{kw}");
        // A longer word that starts with a keyword is a name.
        let (f, d) = parse(&format!("let {kw}2 = 1;"));
        assert!(d.is_empty() && f.items.len() == 1, "{kw}2: {d:?}");
    }
}

#[test]
fn recovery_inside_blocks_reports_every_broken_statement() {
    let src = "workspace { bounds = [-10, 10] x [-10, 10]; hex_side = 1 foo = 2; }\n\
               agent a {\n  start = (0, 0;\n  sensing = 18 umax = 3;\n  controller { Q = diag(1, 1; R = diag(1, 1); }\n  dynamics = -x + ;\n  task = F[0, 5] p &&;\n}\n\
               agent b { start = (0, 0);\n\
               agent c { start = (1, 0); umax = 2 }\n";
    let (_, diags) = parse(src);
    let lines: Vec<usize> = diags
        .iter()
        .map(|d| {
            let at = d.primary.as_ref().map(|l| l.span.start).unwrap_or(0);
            src[..at].matches('\n').count() + 1
        })
        .collect();
    assert_eq!(lines, [1, 3, 4, 5, 6, 7, 10, 10], "{diags:#?}");
    assert!(diags.iter().all(|d| d.code == "E0001"));
    assert!(diags[6]
        .secondary
        .iter()
        .any(|l| l.message.contains("not closed")));
}
