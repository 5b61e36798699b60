// The tutorial pages load no MathJax (nothing is fetched from a CDN): their formulas
// are written as text. mkdocs-jupyter's template asks for a MathJax URL; this is it.
