-- endocrine.lua: the .endo filetype and the `endocrine lsp` language server for Neovim.
--
-- Works on Neovim 0.7 (what Debian 12 installs: no vim.lsp.start, no vim.lsp.config) and on
-- current releases, with no plugin manager and no nvim-lspconfig:
--
--   vim.opt.runtimepath:append("/path/to/endocrine/editors/nvim")   -- or copy lua/endocrine.lua
--   require("endocrine").setup()                                    -- into ~/.config/nvim/lua/
--
-- setup{cmd = {...}} says how to start the server (default {"endocrine", "lsp"}), e.g.
-- {"/path/to/venv/bin/endocrine", "lsp"}; setup{root_markers = {...}} where a workspace starts.
local M = {}

local defaults = { cmd = { "endocrine", "lsp" }, root_markers = { ".git" }, name = "endocrine" }

local function root_dir(path, markers)
  local dir = vim.fn.fnamemodify(path, ":p:h")
  local found = vim.fs and vim.fs.find and vim.fs.find(markers, { path = dir, upward = true })[1]
  if not found then
    for _, m in ipairs(markers) do              -- 0.7 has no vim.fs: findfile/finddir upward
      local f = vim.fn.finddir(m, dir .. ";")
      if f == "" then f = vim.fn.findfile(m, dir .. ";") end
      if f ~= "" then found = vim.fn.fnamemodify(f, ":p"); break end
    end
  end
  if found then return vim.fn.fnamemodify(found:gsub("/$", ""), ":h") end
  return dir
end

local clients = {}                              -- 0.7: one client per root, by hand

local function attach(opts, buf)
  local root = root_dir(vim.api.nvim_buf_get_name(buf), opts.root_markers)
  local config = { name = opts.name, cmd = opts.cmd, root_dir = root,
                   workspace_folders = { { uri = vim.uri_from_fname(root), name = root } } }
  if vim.lsp.start then                         -- 0.8 and later: reuses a running client
    vim.lsp.start(config, { bufnr = buf })
    return
  end
  local id = clients[root]
  if id == nil or vim.lsp.get_client_by_id(id) == nil then
    id = vim.lsp.start_client(config)
    clients[root] = id
  end
  if id then vim.lsp.buf_attach_client(buf, id) end
end

function M.setup(user)
  local opts = vim.tbl_deep_extend("force", defaults, user or {})
  local group = vim.api.nvim_create_augroup("endocrine", { clear = true })
  vim.api.nvim_create_autocmd({ "BufRead", "BufNewFile" }, {
    group = group, pattern = "*.endo", command = "setfiletype endo" })
  vim.api.nvim_create_autocmd("FileType", {
    group = group, pattern = "endo",
    callback = function(args)
      vim.bo[args.buf].commentstring = "# %s"
      attach(opts, args.buf)
    end })
  M.options = opts
end

return M
