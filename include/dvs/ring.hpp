// A fixed-capacity ring of the last N items, oldest first, whose slots are reused: once full, a
// new item takes the oldest one's slot, and an item copied into that slot reuses its storage (a
// vector's capacity, an Eigen vector of the same size). What a loop that runs for hours keeps of
// its last frames without allocating on each one (the change detector's windows, the durable
// controller's frames).
#pragma once

#include <algorithm>
#include <cstddef>
#include <iterator>
#include <vector>

namespace dvs {

template <typename T>
class Ring {
 public:
  /// Room for `capacity` items (at least 1 before anything is pushed; 0 makes a placeholder).
  explicit Ring(int capacity = 0) : slots_(static_cast<std::size_t>(std::max(capacity, 0))) {}

  bool empty() const { return n_ == 0; }
  int size() const { return n_; }
  int capacity() const { return static_cast<int>(slots_.size()); }
  /// Item i, 0 the oldest.
  const T& operator[](int i) const { return slots_[at(i)]; }
  T& back() { return slots_[at(n_ - 1)]; }
  const T& back() const { return slots_[at(n_ - 1)]; }
  /// The slot of a new item at the end: a fresh one, or once full the oldest item's, as it was
  /// (assign into it).
  T& pushBack() {
    if (n_ < capacity()) ++n_;
    else head_ = (head_ + 1) % slots_.size();
    return back();
  }

  class const_iterator {
   public:
    using iterator_category = std::forward_iterator_tag;
    using value_type = T;
    using difference_type = std::ptrdiff_t;
    using pointer = const T*;
    using reference = const T&;
    const_iterator(const Ring* r, int i) : r_(r), i_(i) {}
    const T& operator*() const { return (*r_)[i_]; }
    const T* operator->() const { return &(*r_)[i_]; }
    const_iterator& operator++() {
      ++i_;
      return *this;
    }
    const_iterator operator++(int) {
      const_iterator was = *this;
      ++i_;
      return was;
    }
    bool operator==(const const_iterator& o) const { return r_ == o.r_ && i_ == o.i_; }
    bool operator!=(const const_iterator& o) const { return !(*this == o); }

   private:
    const Ring* r_;
    int i_;
  };
  const_iterator begin() const { return {this, 0}; }
  const_iterator end() const { return {this, n_}; }

 private:
  std::size_t at(int i) const { return (head_ + static_cast<std::size_t>(i)) % slots_.size(); }
  std::vector<T> slots_;
  std::size_t head_ = 0;
  int n_ = 0;
};

}  // namespace dvs
