" .mitlsys problem files (mitlc)
au BufRead,BufNewFile *.mitlsys set filetype=mitlsys
