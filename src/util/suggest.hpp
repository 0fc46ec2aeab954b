// "Did you mean" for misspelt names (command-line options and commands, parameter keys).
#pragma once

#include <cstddef>
#include <string>
#include <vector>

namespace emden {

// Edits (insertion, deletion, substitution, swap of two neighbours) that turn a into b.
std::size_t edit_distance(const std::string& a, const std::string& b);

// The candidate nearest to `word`, or "" when none is near enough to be a likely misspelling
// (at most one edit per three characters of `word`, and at most three); ties go to the first.
std::string nearest_name(const std::string& word, const std::vector<std::string>& candidates);

// " (did you mean 'X'?)" for nearest_name's X, or "" when there is none.
std::string did_you_mean(const std::string& word, const std::vector<std::string>& candidates);

}  // namespace emden
