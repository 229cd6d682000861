"""Which words mean the same: WordNet synsets, for the featurizer's ``similar_to_unit`` goal-match channel.

MiniWoB's click-checkboxes-soft asks for "words similar to big" and shows a box labelled "huge". The paper's
DOMnet knows the two are close from pretrained GloVe vectors; none can be downloaded here, and a few thousand
episodes cannot teach a hashed embedding every synonym pair. So the featurizer asks WordNet, Princeton's lexical
database, in the file format that Debian's ``wordnet-base`` (``/usr/share/wordnet``) and NLTK's ``wordnet`` corpus
share. Two words are *related* when they share a synset, after one similar-to hop from adjective satellites to
their head: huge -> {large, big} <- enormous. Inflections reach their base form by WordNet's own rules (exception
lists, then suffix rules), so "rabbits" finds "rabbit". One step wider from one side only (also-see, verb group,
hypernym) catches "adore" for "love" and "bunny" for "rabbit" without making siblings (cat, dog) related.

It is a coarse prior, not a judge: on click-checkboxes-soft's 34 word groups it relates 76% of same-group pairs and
0.5% of other pairs (colour adjectives are all satellites of "chromatic", so red ~ blue). The network weighs the
channel against the others and its own word embeddings.

Nothing is loaded up front: the files are memory-mapped, a word is a binary search in its sorted index file, and
a synset is one line of the data file, since WordNet's synset ids are byte offsets.
"""

from __future__ import annotations

import mmap
import os
from functools import lru_cache
from pathlib import Path

# WordNet file suffixes by part of speech (n, v, a, r); adjective satellites (s) live in the adjective files.
_POS_FILES = {"n": "noun", "v": "verb", "a": "adj", "r": "adv"}
# WordNet's morphy suffix rules: (inflected suffix, base suffix), tried after the exception lists.
_SUFFIX_RULES = {
    "n": (("s", ""), ("ses", "s"), ("xes", "x"), ("zes", "z"), ("ches", "ch"), ("shes", "sh"), ("men", "man"),
          ("ies", "y")),
    "v": (("s", ""), ("ies", "y"), ("es", "e"), ("es", ""), ("ed", "e"), ("ed", ""), ("ing", "e"), ("ing", "")),
    "a": (("er", ""), ("est", ""), ("er", "e"), ("est", "e")),
    "r": (),
}
SIMILAR_TO = "&"  # the pointer from an adjective satellite to its head synset, and back
NEAR_POINTERS = ("^", "$", "@", "&")  # also see, verb group, hypernym, similar to
ENV_VAR = "WEBAGENT_WORDNET"


def candidate_dirs() -> list[Path]:
    """Where a WordNet database may be, in order: $WEBAGENT_WORDNET, Debian's package, NLTK's data folders."""
    dirs = [Path(os.environ[ENV_VAR])] if os.environ.get(ENV_VAR) else []
    dirs.append(Path("/usr/share/wordnet"))
    nltk_roots = [*os.environ.get("NLTK_DATA", "").split(os.pathsep), str(Path.home() / "nltk_data"),
                  "/usr/share/nltk_data", "/usr/local/share/nltk_data", "/usr/lib/nltk_data"]
    dirs += [Path(root) / "corpora" / "wordnet" for root in nltk_roots if root]
    return dirs


def find_wordnet() -> Path | None:
    """The first candidate folder holding all four index and data files, or None."""
    for folder in candidate_dirs():
        if all((folder / f"{kind}.{name}").is_file() for name in _POS_FILES.values() for kind in ("index", "data")):
            return folder
    return None


class WordNet:
    """``WordNet(folder).related("big", "huge")``; words are matched lower-cased, spaces as underscores."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self._exceptions: dict[str, dict[str, tuple[str, ...]]] = {}  # pos -> inflected -> bases
        self._files: dict[tuple[str, str], mmap.mmap] = {}  # (index | data, pos) -> the mapped file
        self.synsets = lru_cache(maxsize=65536)(self._synsets)
        self.senses = lru_cache(maxsize=65536)(self._senses)
        self.near = lru_cache(maxsize=65536)(self._near)
        self.related = lru_cache(maxsize=262144)(self._related)

    def _mapped(self, kind: str, pos: str) -> mmap.mmap:
        """A memory-mapped index or data file: nothing is parsed up front, and no file offset is shared after a
        fork."""
        if (kind, pos) not in self._files:
            with open(self.folder / f"{kind}.{_POS_FILES[pos]}", "rb") as handle:
                self._files[kind, pos] = mmap.mmap(handle.fileno(), 0, access=mmap.ACCESS_READ)
        return self._files[kind, pos]

    def _synsets(self, lemma: str, pos: str) -> tuple[int, ...]:
        """The synset offsets of ``lemma`` as ``pos``, by binary search: index files are sorted byte-wise (their
        licence header lines start with spaces, so they sort first)."""
        data, key = self._mapped("index", pos), lemma.encode("utf-8") + b" "
        lo, hi = 0, len(data)
        while lo < hi:
            start = data.rfind(b"\n", 0, (lo + hi) // 2) + 1  # the line holding the midpoint
            end = data.find(b"\n", start)
            end = len(data) if end < 0 else end
            line = data[start:end]
            if line.startswith(key):
                # lemma pos synset_cnt p_cnt [ptr_symbol...] sense_cnt tagsense_cnt synset_offset...
                fields = line.split()
                n_synsets, n_pointers = int(fields[2]), int(fields[3])
                return tuple(int(o) for o in fields[6 + n_pointers: 6 + n_pointers + n_synsets])
            lo, hi = (end + 1, hi) if line < key else (lo, start)
        return ()

    def _exception_table(self, pos: str) -> dict[str, tuple[str, ...]]:
        if pos not in self._exceptions:
            exc = self.folder / f"{_POS_FILES[pos]}.exc"
            lines = exc.read_text(encoding="utf-8", errors="replace").splitlines() if exc.is_file() else []
            self._exceptions[pos] = {inflected: tuple(bases) for inflected, *bases in map(str.split, lines) if bases}
        return self._exceptions[pos]

    def base_forms(self, word: str, pos: str) -> list[str]:
        """The word itself if WordNet lists it, else its bases by exception list or suffix rule (WordNet's morphy)."""
        if self.synsets(word, pos):
            return [word]
        bases = [b for b in self._exception_table(pos).get(word, ()) if self.synsets(b, pos)]
        bases += [word[: -len(old)] + new for old, new in _SUFFIX_RULES[pos]
                  if word.endswith(old) and len(word) > len(old) and self.synsets(word[: -len(old)] + new, pos)]
        return list(dict.fromkeys(bases))

    def _synset_line(self, pos: str, offset: int) -> list[str]:
        data = self._mapped("data", pos)
        return data[offset: data.find(b"\n", offset)].decode("utf-8", errors="replace").split()

    def __reduce__(self) -> tuple[object, tuple[Path]]:
        """Pickles as its folder (a Ray worker opens its own reader)."""
        return open_wordnet, (self.folder,)

    def _senses(self, word: str) -> frozenset[tuple[str, int]]:
        """(pos, synset offset) of every sense of ``word``, plus the heads an adjective satellite is similar to."""
        word = word.lower().replace(" ", "_")
        found: set[tuple[str, int]] = set()
        for pos in _POS_FILES:
            for base in self.base_forms(word, pos):
                for offset in self.synsets(base, pos):
                    found.add((pos, offset))
                    if pos == "a":
                        found.update(self._pointers(pos, offset, (SIMILAR_TO,)))
        return frozenset(found)

    def _near(self, word: str) -> frozenset[tuple[str, int]]:
        """``senses`` one step wider: also-see, verb-group and hypernym neighbours (adore -> love, bunny -> rabbit)."""
        found = set(self.senses(word))
        for pos, offset in self.senses(word):
            found.update(self._pointers(pos, offset, NEAR_POINTERS))
        return frozenset(found)

    def pointers_of(self, sense: tuple[str, int]) -> list[tuple[str, int]]:
        """The senses one ``_near`` step from ``sense`` (also-see, verb group, hypernym, similar to)."""
        return self._pointers(sense[0], sense[1], NEAR_POINTERS)

    def _pointers(self, pos: str, offset: int, symbols: tuple[str, ...]) -> list[tuple[str, int]]:
        # synset_offset lex_filenum ss_type w_cnt (word lex_id){w_cnt} p_cnt (symbol offset pos source_target)*
        fields = self._synset_line(pos, offset)
        n_words = int(fields[3], 16)
        at = 4 + 2 * n_words
        pointers = fields[at + 1: at + 1 + 4 * int(fields[at])]
        return [("a" if pointers[i + 2] == "s" else pointers[i + 2], int(pointers[i + 1]))
                for i in range(0, len(pointers), 4) if pointers[i] in symbols]

    def _related(self, a: str, b: str) -> bool:
        """Same word, a shared sense, or one word's sense one step (``_near``) from the other's. The step is taken
        from one side only, so two words are not related merely for sharing a hypernym (cat, dog -> carnivore)."""
        if a == b:
            return True
        return not (self.senses(a).isdisjoint(self.near(b)) and self.near(a).isdisjoint(self.senses(b)))


@lru_cache(maxsize=4)
def open_wordnet(folder: Path) -> WordNet:
    """One shared reader per folder and process."""
    return WordNet(folder)
