"""Rendering, apart from the results: terminal tables (`text`), figures (`plots`,
`optimise_plots`), atomic output files and CSV (`io`) and the paper's reproduction
page (`reproduction`)."""
