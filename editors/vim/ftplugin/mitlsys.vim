" Vim filetype plugin
" Language: mitlsys (mitlc problem files, docs/language.md)

if exists("b:did_ftplugin")
  finish
endif
let b:did_ftplugin = 1

setlocal commentstring=//\ %s
setlocal comments=s1:/*,mb:*,ex:*/,://
setlocal formatoptions-=t formatoptions+=croql
" Identifiers are [A-Za-z_][A-Za-z0-9_]* (so `a2.x` is three words, as in the language).
setlocal iskeyword=a-z,A-Z,48-57,_

let b:undo_ftplugin = "setlocal commentstring< comments< formatoptions< iskeyword<"
