// The VS Code client of the endocrine language server: starts `endocrine lsp` (stdio) for
// .endo files. The command is the setting endocrine.server.command.
"use strict";
const vscode = require("vscode");
const { LanguageClient, TransportKind } = require("vscode-languageclient/node");

let client;

function activate(context) {
  const cmd = vscode.workspace.getConfiguration("endocrine").get("server.command", ["endocrine", "lsp"]);
  const serverOptions = { command: cmd[0], args: cmd.slice(1), transport: TransportKind.stdio };
  const clientOptions = {
    documentSelector: [{ scheme: "file", language: "endo" }, { scheme: "untitled", language: "endo" }],
    synchronize: { fileEvents: vscode.workspace.createFileSystemWatcher("**/*.endo") },
  };
  client = new LanguageClient("endocrine", "endocrine language server", serverOptions, clientOptions);
  context.subscriptions.push({ dispose: () => client && client.stop() });
  return client.start().catch((err) => {
    vscode.window.showErrorMessage(
      `endocrine: cannot start '${cmd.join(" ")}' (${err.message}). ` +
      'Install it with: pip install "endocrine[lsp]", or set endocrine.server.command.');
  });
}

function deactivate() {
  return client ? client.stop() : undefined;
}

module.exports = { activate, deactivate };
