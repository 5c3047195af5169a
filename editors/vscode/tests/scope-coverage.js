// Fails unless every scope name the grammar can emit is asserted (positively) at least once
// in tests/*.test.mitlsys, so a new grammar rule cannot land untested.
"use strict";
const fs = require("fs");
const path = require("path");

const grammarPath = path.join(__dirname, "..", "syntaxes", "mitlsys.tmLanguage.json");
const grammar = JSON.parse(fs.readFileSync(grammarPath, "utf8"));

const scopes = new Set();
(function walk(node) {
  if (Array.isArray(node)) return node.forEach(walk);
  if (node && typeof node === "object") {
    for (const [key, value] of Object.entries(node)) {
      if ((key === "name" || key === "contentName") && typeof value === "string") {
        value.split(/\s+/).forEach((s) => scopes.add(s));
      } else {
        walk(value);
      }
    }
  }
})(grammar.repository);
for (const p of grammar.patterns) if (p.name) scopes.add(p.name);

// Positive scopes of every assertion line: `// ^^^ a b - c d` or `// <--- a b - c`.
const asserted = new Set();
const testDir = __dirname;
const files = fs.readdirSync(testDir).filter((f) => f.endsWith(".test.mitlsys"));
for (const f of files) {
  for (const line of fs.readFileSync(path.join(testDir, f), "utf8").split("\n")) {
    const m = /^\/\/\s*(?:\^+|<~*-+)\s+(.*)$/.exec(line);
    if (!m) continue;
    const positive = m[1].split(/\s+-\s+|^-\s+/)[0];
    positive.split(/\s+/).filter(Boolean).forEach((s) => asserted.add(s));
  }
}

const missing = [...scopes].filter((s) => !asserted.has(s)).sort();
console.log(`scope coverage: ${scopes.size - missing.length} of ${scopes.size} grammar scopes asserted in ${files.length} test files`);
if (missing.length > 0) {
  console.error("scopes never asserted:\n  " + missing.join("\n  "));
  process.exit(1);
}
