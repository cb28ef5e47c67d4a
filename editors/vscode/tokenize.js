// Tokenize files with the real TextMate engine (vscode-textmate + vscode-oniguruma, as VS Code
// does) and print, per file, per line, the tokens as [start, end, innermost scope].
// Used by tests/test_editor.py when those npm packages are installed:
//   npm install --prefix editors/vscode vscode-textmate vscode-oniguruma
"use strict";
const fs = require("fs");
const path = require("path");
const vsctm = require("vscode-textmate");
const oniguruma = require("vscode-oniguruma");

const wasm = fs.readFileSync(require.resolve("vscode-oniguruma/release/onig.wasm")).buffer;
const onigLib = oniguruma.loadWASM(wasm).then(() => ({
  createOnigScanner: (patterns) => new oniguruma.OnigScanner(patterns),
  createOnigString: (s) => new oniguruma.OnigString(s),
}));
const registry = new vsctm.Registry({
  onigLib,
  loadGrammar: async (scopeName) => {
    if (scopeName !== "source.endo") return null;
    const file = path.join(__dirname, "syntaxes", "endo.tmLanguage.json");
    return vsctm.parseRawGrammar(fs.readFileSync(file, "utf8"), file);
  },
});

registry.loadGrammar("source.endo").then((grammar) => {
  const out = {};
  for (const file of process.argv.slice(2)) {
    let rule = vsctm.INITIAL;
    out[file] = fs.readFileSync(file, "utf8").split("\n").map((line) => {
      const r = grammar.tokenizeLine(line, rule);
      rule = r.ruleStack;
      return r.tokens.map((t) => [t.startIndex, t.endIndex, t.scopes[t.scopes.length - 1]]);
    });
  }
  process.stdout.write(JSON.stringify(out));
});
