" Checks editors/vim/syntax/mitlsys.vim against the scope assertions of the VS Code
" grammar tests (editors/vscode/tests/*.test.mitlsys), through a map from TextMate
" scopes to this syntax's groups. Run by editors/test.sh:
"   MITLSYS_TEST_OUT=result.txt vim -Nu NONE -es -c 'set rtp^=editors/vim' \
"     -c 'filetype plugin on' -c 'syntax on' -S editors/vim/test/check.vim FILES...
" Writes one line per failure and a summary to $MITLSYS_TEST_OUT, exits non-zero on
" a failure (or when a file does not get the mitlsys filetype).

" TextMate scope (less `.mitlsys`) -> vim group; the longest matching prefix wins.
" Scopes without an entry (punctuation of comments, brackets) are not checked.
let s:map = {
      \ 'comment.line.double-slash': 'mitlsysLineComment',
      \ 'comment.block': 'mitlsysBlockComment',
      \ 'keyword.other.todo': 'mitlsysTodo',
      \ 'storage.type.item': 'mitlsysItem',
      \ 'keyword.other.setting': 'mitlsysSetting',
      \ 'keyword.other.shape': 'mitlsysShape',
      \ 'constant.language.robustness': 'mitlsysRobustness',
      \ 'constant.language.boolean': 'mitlsysBoolean',
      \ 'constant.language.infinity': 'mitlsysInfinity',
      \ 'keyword.control.temporal': 'mitlsysTemporal',
      \ 'keyword.operator.logical': 'mitlsysLogical',
      \ 'keyword.operator.product': 'mitlsysProduct',
      \ 'keyword.operator.arithmetic': 'mitlsysArith',
      \ 'keyword.operator.assignment': 'mitlsysAssign',
      \ 'keyword.operator.union': 'mitlsysUnion',
      \ 'meta.interval': 'mitlsysInterval',
      \ 'punctuation.definition.interval': 'mitlsysIntervalBracket',
      \ 'punctuation.separator.interval': 'mitlsysIntervalComma',
      \ 'constant.numeric': 'mitlsysNumber',
      \ 'support.function.builtin': 'mitlsysFunction',
      \ 'support.constant.math': 'mitlsysConstant',
      \ 'variable.language.state': 'mitlsysState',
      \ 'variable.language.input': 'mitlsysInput',
      \ 'variable.other.property.component': 'mitlsysComponent',
      \ 'variable.other': 'mitlsysIdentifier',
      \ 'entity.name.type.agent': 'mitlsysAgentName',
      \ 'entity.name.type.region': 'mitlsysRegionName',
      \ 'entity.name.constant.let': 'mitlsysLetName',
      \ 'entity.name.label.proposition': 'mitlsysLabelName',
      \ 'punctuation.terminator.statement': 'mitlsysDelimiter',
      \ 'punctuation.separator.comma': 'mitlsysDelimiter',
      \ 'punctuation.accessor': 'mitlsysDelimiter',
      \ 'punctuation.section.block': 'mitlsysDelimiter',
      \ 'punctuation.section.brackets': 'mitlsysDelimiter',
      \ 'invalid.illegal': 'mitlsysError',
      \ }

function! s:Group(scope) abort
  let l:s = substitute(a:scope, '\.mitlsys$', '', '')
  let l:best = ''
  for l:key in keys(s:map)
    if (l:s ==# l:key || stridx(l:s, l:key . '.') == 0) && len(l:key) > len(l:best)
      let l:best = l:key
    endif
  endfor
  return l:best ==# '' ? '' : s:map[l:best]
endfunction

" Group names at a byte column: the whole stack, plus the item that colours it (a
" region's matchgroup shows only there). An interval's closing bracket is its
" region's end match, whose stack lacks the region itself: count it in.
function! s:Groups(lnum, col) abort
  let l:names = map(synstack(a:lnum, a:col), 'synIDattr(v:val, "name")')
  call add(l:names, synIDattr(synID(a:lnum, a:col, 0), 'name'))
  if index(l:names, 'mitlsysIntervalBracket') >= 0
    call add(l:names, 'mitlsysInterval')
  endif
  return l:names
endfunction

let s:out = []
let s:checks = 0
let s:failures = 0
let s:files = 0
let s:passed = {}

function! s:Check(file) abort
  execute 'silent edit ' . fnameescape(a:file)
  if &filetype !=# 'mitlsys'
    call add(s:out, a:file . ': filetype is "' . &filetype . '", not mitlsys')
    let s:failures += 1
    return
  endif
  let s:files += 1
  let l:target = 0
  for l:lnum in range(1, line('$'))
    let l:text = getline(l:lnum)
    let l:m = matchlist(l:text, '^//\(\s*\)\(\^\+\|<\~*-\+\)\s\+\(.*\)$')
    if empty(l:m) || l:lnum == 1
      if l:text !~# '^//\s*\%(\^\|<\~*-\)'
        let l:target = l:lnum
      endif
      continue
    endif
    " character columns (0-based) the assertion covers
    if l:m[2][0] ==# '<'
      let l:skip = len(matchstr(l:m[2], '\~*'))
      let l:cols = range(l:skip, l:skip + len(matchstr(l:m[2], '-\+')) - 1)
    else
      let l:first = 2 + len(l:m[1])
      let l:cols = range(l:first, l:first + len(l:m[2]) - 1)
    endif
    let l:parts = split(l:m[3], '\%(^\|\s\)-\%(\s\|$\)', 1)
    let l:want = split(get(l:parts, 0, ''))
    let l:avoid = split(join(l:parts[1:]))
    let l:line = getline(l:target)
    for l:c in l:cols
      let l:byte = byteidx(l:line, l:c)
      if l:byte < 0
        continue
      endif
      let l:have = s:Groups(l:target, l:byte + 1)
      for [l:scopes, l:present] in [[l:want, 1], [l:avoid, 0]]
        for l:scope in l:scopes
          let l:group = s:Group(l:scope)
          if l:group ==# ''
            continue
          endif
          let s:checks += 1
          if (index(l:have, l:group) >= 0) != l:present
            let s:failures += 1
            call add(s:out, printf('%s:%d:%d: %s %s (for %s), have [%s]', a:file, l:target,
                  \ l:c + 1, l:present ? 'missing' : 'unwanted', l:group, l:scope, join(l:have, ' ')))
          elseif l:present
            let s:passed[l:group] = 1
          endif
        endfor
      endfor
    endfor
  endfor
endfunction

for s:file in argv()
  call s:Check(s:file)
endfor
" Every group of the map must have been seen where the grammar tests expect it.
for s:group in sort(uniq(sort(values(s:map))))
  if !has_key(s:passed, s:group)
    call add(s:out, 'never checked positively: ' . s:group)
    let s:failures += 1
  endif
endfor
if v:errmsg !=# ''
  call add(s:out, 'vim error: ' . v:errmsg)
  let s:failures += 1
endif
call add(s:out, printf('vim syntax: %d checks in %d files, %d failed', s:checks, s:files, s:failures))
call writefile(s:out, $MITLSYS_TEST_OUT)
if s:failures > 0 || s:files == 0
  cquit
endif
qall!
