"""The paper's experiments (Kasaei et al., Sec. V): Table I (``table``), Fig. 6 (``behaviour``), Fig. 7 (``radial``),
Fig. 8 (``noise``) and Sec. V-E (``walk``), one ``python -m experiments.paper.<name>`` command each
(docs/results.md)."""
