   
; only a comment
