#include "accel/registry.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace canopy {

#define CANOPY_STRUCTURE(name) const StructureType& name##_structure();
#include "accel/structures.def"
#undef CANOPY_STRUCTURE

namespace {

std::string lower(std::string s) {
    std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
    return s;
}

// Every knob once, in `list`'s order; a knob two structures declare must be
// declared alike (it is one option).
std::vector<Knob> knobs_of(const std::vector<const StructureType*>& list) {
    std::vector<Knob> knobs;
    for (const StructureType* t : list)
        for (const Knob& k : t->knobs) {
            const auto same = std::find_if(knobs.begin(), knobs.end(), [&](const Knob& s) { return s.name == k.name; });
            if (same == knobs.end())
                knobs.push_back(k);
            else if (same->value != k.value || same->min != k.min || same->max != k.max || same->integer != k.integer ||
                     same->choices != k.choices)
                throw std::logic_error("knob " + k.name + " is declared differently by two structures");
        }
    return knobs;
}

}  // namespace

std::string knob_value_text(double v) {
    char text[32];
    std::snprintf(text, sizeof text, "%.9g", v);
    return text;
}

std::string knob_value_text(const Knob& knob, double v) {
    if (!knob.choices.empty() && v >= 0.0 && v < double(knob.choices.size()) && v == std::floor(v))
        return knob.choices[size_t(v)];
    return knob_value_text(v);
}

Knob choice_knob(std::string name, std::string help, std::vector<std::string> names) {
    Knob k;
    k.name = std::move(name);
    help += " (";
    for (size_t i = 0; i < names.size(); ++i)
        help += (i == 0 ? "" : i + 1 == names.size() ? " or " : ", ") + names[i];
    k.help = help + ")";
    k.value = 0.0;
    k.min = 0.0;
    k.max = double(names.size()) - 1.0;
    k.integer = true;
    k.choices = std::move(names);
    return k;
}

const std::vector<const StructureType*>& structures() {
    static const std::vector<const StructureType*> list = [] {
        std::vector<const StructureType*> l{
#define CANOPY_STRUCTURE(name) &name##_structure(),
#include "accel/structures.def"
#undef CANOPY_STRUCTURE
        };
        knobs_of(l);  // a shared knob's declarations must agree before anything uses the list
        return l;
    }();
    return list;
}

const StructureType& default_structure() { return *structures().front(); }

const StructureType* find_structure(const std::string& name) {
    const std::string n = lower(name);
    for (const StructureType* t : structures())
        if (t->name == n) return t;
    return nullptr;
}

const StructureType& structure_type(const std::string& name) {
    if (const StructureType* t = find_structure(name)) return *t;
    throw std::invalid_argument("unknown structure '" + name + "' (" + structure_list() + ")");
}

std::vector<std::string> structure_names() {
    std::vector<std::string> names;
    for (const StructureType* t : structures()) names.push_back(t->name);
    return names;
}

std::string structure_list(const std::string& last_word) {
    const std::vector<std::string> names = structure_names();
    std::string s;
    for (size_t i = 0; i < names.size(); ++i) {
        if (i > 0) s += i + 1 == names.size() ? " " + last_word + " " : ", ";
        s += names[i];
    }
    return s;
}

const std::vector<Knob>& registered_knobs() {
    static const std::vector<Knob> knobs = knobs_of(structures());
    return knobs;
}

Params::Params() {
    for (const Knob& k : registered_knobs()) values_[k.name] = k.value;
}

void Params::set(const std::string& knob, double value, bool check_range) {
    for (const Knob& k : registered_knobs()) {
        if (k.name != knob) continue;
        if ((check_range && !(value >= k.min && value <= k.max)) || (k.integer && value != std::floor(value)))
            throw std::invalid_argument(knob + " " + knob_value_text(value) + ": not " + (k.integer ? "an integer " : "") +
                                        "in [" + knob_value_text(k.min) + ", " + knob_value_text(k.max) + "]");
        values_[knob] = value;
        return;
    }
    throw std::invalid_argument("no structure has the knob " + knob);
}

double Params::number(const std::string& knob) const {
    const auto it = values_.find(knob);
    if (it == values_.end()) throw std::logic_error("no structure declares the knob " + knob);
    return it->second;
}

}  // namespace canopy
