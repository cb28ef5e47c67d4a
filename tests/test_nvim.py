"""The Neovim set-up of docs/editor.md (editors/nvim/lua/endocrine.lua), driven by a real
`nvim --headless`: the .endo filetype, the server attached, its diagnostics, a hover, and the
diagnostics following an edit. Skipped, saying so, where no nvim is installed (on Debian:
apt-get install neovim, which gives 0.7, the oldest release the set-up supports)."""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("pygls", reason="the language server needs the 'lsp' extra (pygls)")

ROOT = Path(__file__).resolve().parents[1]
NVIM = shutil.which("nvim")

PROBE = r"""
local out = { version = vim.version().major .. "." .. vim.version().minor, filetype = vim.bo.filetype }
local function diags()
  local t = {}
  for _, d in ipairs(vim.diagnostic.get(0)) do
    table.insert(t, { code = d.code, line = d.lnum, col = d.col, message = d.message })
  end
  return t
end
vim.wait(60000, function() return #vim.diagnostic.get(0) > 0 end, 50)
out.diagnostics = diags()
local clients = vim.lsp.get_clients and vim.lsp.get_clients({ bufnr = 0 }) or vim.lsp.buf_get_clients(0)
out.clients = {}
for _, c in pairs(clients) do table.insert(out.clients, c.name) end
local line = vim.fn.search("^hormone hunger") - 1
local res = vim.lsp.buf_request_sync(0, "textDocument/hover",
  { textDocument = { uri = vim.uri_from_bufnr(0) }, position = { line = line, character = 10 } }, 30000)
out.hover = ""
for _, r in pairs(res or {}) do
  if r.result and r.result.contents then out.hover = r.result.contents.value or "" end
end
-- fix the typo in the buffer: the diagnostics follow the edit
local typo = vim.fn.search("deliverd") - 1
local text = vim.api.nvim_buf_get_lines(0, typo, typo + 1, false)[1]
vim.api.nvim_buf_set_lines(0, typo, typo + 1, false, { (text:gsub("deliverd", "delivered")) })
vim.wait(60000, function() return #vim.diagnostic.get(0) == 0 end, 50)
out.after_edit = diags()
local f = io.open(vim.env.ENDO_PROBE_OUT, "w")
f:write(vim.fn.json_encode(out))
f:close()
vim.cmd("qa!")
"""


@pytest.mark.skipif(NVIM is None, reason="nvim is not installed (apt-get install neovim)")
def test_neovim_setup_attaches_the_server(tmp_path):
    model = tmp_path / "sleep.endo"
    model.write_text((ROOT / "models" / "ch4" / "sleep.endo").read_text().replace(
        "stimulus gamma_h * delivered", "stimulus gamma_h * deliverd"))
    cmd = ", ".join(json.dumps(a) for a in (sys.executable, "-m", "endocrine", "lsp"))
    (tmp_path / "init.lua").write_text(
        f'vim.opt.runtimepath:append({json.dumps(str(ROOT / "editors" / "nvim"))})\n'
        f'require("endocrine").setup({{ cmd = {{ {cmd} }} }})\n')
    (tmp_path / "probe.lua").write_text(PROBE)
    out = tmp_path / "out.json"
    run = subprocess.run([NVIM, "--headless", "--clean", "-u", str(tmp_path / "init.lua"), str(model),
                          "-c", f"luafile {tmp_path / 'probe.lua'}"], cwd=tmp_path, capture_output=True,
                         text=True, timeout=240, env={"ENDO_PROBE_OUT": str(out), "HOME": str(tmp_path),
                                                      "PATH": "/usr/bin:/bin"})
    assert out.is_file(), (run.returncode, run.stdout[-2000:], run.stderr[-2000:])
    got = json.loads(out.read_text())
    assert got["filetype"] == "endo" and got["clients"] == ["endocrine"], got
    line = model.read_text().split("\n").index("    stimulus gamma_h * deliverd")
    assert [(d["code"], d["line"], d["col"]) for d in got["diagnostics"]] == [("E104", line, 23)]
    assert "did you mean 'delivered'?" in got["diagnostics"][0]["message"]
    assert "**hormone** `hunger`" in got["hover"] and "| settling point | 5 |" in got["hover"]
    assert got["after_edit"] == []
    print(f"nvim {got['version']}")
