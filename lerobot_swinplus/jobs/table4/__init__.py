"""`swinplus-table4`, Table 4 of the paper on our data: its CLI (`cli`), one cell (`cells`), the
results page (`results`) and the claims it decides (`claims`)."""
