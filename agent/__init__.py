"""agent: the fuzzy artificial-empathy brain (fuzzification, similarity, knowledge, memory, decision, learning)."""
