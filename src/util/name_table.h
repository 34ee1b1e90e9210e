// An enum's names, written once: each enum's name() and parse() functions
// read the same table instead of a switch and a list of their own.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <string_view>
#include <utility>

namespace canopy {

template <class E, size_t N>
struct NameTable {
    std::array<std::pair<E, const char*>, N> entries;

    const char* name(E e) const {
        for (const auto& [value, text] : entries)
            if (value == e) return text;
        return "?";
    }
    std::optional<E> find(std::string_view text) const {
        for (const auto& [value, name] : entries)
            if (text == name) return value;
        return std::nullopt;
    }
    // "a, b or c", for messages.
    std::string list(const char* last = "or") const {
        std::string s;
        for (size_t i = 0; i < N; ++i) {
            if (i > 0) s += i + 1 == N ? std::string(" ") + last + " " : ", ";
            s += entries[i].second;
        }
        return s;
    }
};

template <class E, class... Entries>
constexpr NameTable<E, sizeof...(Entries)> name_table(Entries... entries) {
    return NameTable<E, sizeof...(Entries)>{{entries...}};
}

}  // namespace canopy
