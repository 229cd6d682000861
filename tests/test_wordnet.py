"""WordNet synonyms for goal matching: the reader, the featurizer's similar_to_unit channel, and a machine without
WordNet (skipped where no WordNet database is installed: install.sh adds Debian's wordnet-base)."""

from __future__ import annotations

import pickle

import pytest

from webagent.core import DOMElement, Goal, Observation
from webagent.policies import featurize
from webagent.policies.featurize import Featurizer
from webagent.policies.featurizer_config import FeaturizationError, FeaturizerConfig
from webagent.policies.goal_units import MATCH_CHANNELS
from webagent.policies.wordnet import find_wordnet, open_wordnet

FOLDER = find_wordnet()
needs_wordnet = pytest.mark.skipif(FOLDER is None, reason="no WordNet database on this machine")
SIMILAR = MATCH_CHANNELS.index("similar_to_unit")


def _labels_page(*texts: str) -> Observation:
    body = DOMElement(ref=1, tag="body", is_leaf=False, width=400.0, height=400.0)
    labels = tuple(DOMElement(ref=2 + i, parent=1, depth=2, tag="label", text=text, top=20.0 * i, width=60.0,
                              height=12.0) for i, text in enumerate(texts))
    return Observation(goal=Goal(fields={"target 0": "big", "target 1": "rabbits"}), elements=(body, *labels))


@needs_wordnet
def test_related_words_share_a_sense_or_are_one_step_apart() -> None:
    assert FOLDER is not None
    wordnet = open_wordnet(FOLDER)
    assert wordnet.related("big", "huge") and wordnet.related("huge", "enormous")  # satellites of one head
    assert wordnet.related("rabbits", "bunny")  # an inflection, then a hypernym step from one side
    assert wordnet.related("TV", "television")
    assert not wordnet.related("cat", "dog")  # siblings under "carnivore": one hypernym step from one side only
    assert not wordnet.related("big", "rabbit") and not wordnet.related("zxqv", "zxqv ")
    assert pickle.loads(pickle.dumps(wordnet)) is wordnet  # a Ray worker reopens the folder


@needs_wordnet
def test_similar_to_unit_marks_synonyms_of_short_texts() -> None:
    page = _labels_page("huge", "bunny", "red", "a huge long sentence of body text")
    features = Featurizer().featurize(page)
    similar = features.arrays["match"][:, :, SIMILAR]
    rows = {ref: similar[features.index_of(ref)].tolist() for ref in (2, 3, 4, 5)}
    assert rows == {2: [1, 0], 3: [0, 1], 4: [0, 0], 5: [0, 0]}  # huge~big, bunny~rabbits; long texts: not compared
    assert Featurizer().config.synonyms == "wordnet"  # "auto" resolved, and stored as such in checkpoints


def test_without_wordnet_auto_turns_the_channel_off_and_a_wordnet_policy_says_what_to_install(monkeypatch) -> None:
    monkeypatch.setattr(featurize, "find_wordnet", lambda: None)
    plain = Featurizer()
    assert plain.config.synonyms == "none"
    assert plain.featurize(_labels_page("huge", "bunny")).arrays["match"][:, :, SIMILAR].sum() == 0
    with pytest.raises(FeaturizationError, match="no WordNet database was found .*`apt install wordnet-base`"):
        Featurizer(FeaturizerConfig(synonyms="wordnet"))


@needs_wordnet
def test_an_instruction_word_training_never_used_reads_as_the_verbs_wordnet_relates_it_to() -> None:
    from webagent.policies.goal_units import instruction_vocabulary

    training = [Goal(utterance='Delete "buy milk"', fields={"kind": "delete", "title": "buy milk"}),
                Goal(utterance="Check off walk the dog", fields={"kind": "complete", "title": "walk the dog"})]
    words = instruction_vocabulary(training)
    assert words == ("check", "delete", "off")  # field values and quoted text are not instruction words
    plain = Featurizer(FeaturizerConfig(goal_view="language"))
    backoff = Featurizer(FeaturizerConfig(goal_view="language", instruction_words=words))
    page = _labels_page("erase me")

    def pieces(featurizer: Featurizer, utterance: str) -> list[list[int]]:
        arrays = featurizer.featurize(page.model_copy(update={"goal": Goal(utterance=utterance)})).arrays
        return arrays["unit_value_pieces"].tolist()

    erase, delete = pieces(backoff, 'Erase "erase me"'), pieces(backoff, 'Delete "erase me"')
    assert erase[0] == delete[0]  # "Erase" reads as "delete"
    assert erase[2:] == delete[2:]  # quoted text reads as itself: "erase" there stays a value
    assert pieces(plain, 'Erase "erase me"')[0] != delete[0]  # without the words, every word is itself
    assert pieces(backoff, "Tick it")[0] == pieces(backoff, "check")[0] != pieces(plain, "Tick it")[0]
    assert pieces(backoff, "zxqv it")[0] == pieces(plain, "zxqv it")[0]  # unknown to WordNet: itself


@needs_wordnet
def test_of_an_unknown_verbs_senses_the_most_common_one_that_reaches_an_instruction_word_decides() -> None:
    """"drop" reaches "remove" by a more common sense (shed, throw away) than the one that reaches "change", so it
    reads as "remove" alone; "erase" still reads as "delete"."""
    from webagent.policies.goal_units import instruction_readings
    from webagent.policies.wordnet import find_wordnet, open_wordnet

    wordnet = open_wordnet(find_wordnet())
    vocabulary = frozenset({"change", "remove", "delete", "rename", "mark", "done", "from", "the", "list"})
    assert instruction_readings('Drop "buy milk"', vocabulary, wordnet)[0] == "remove"
    assert instruction_readings('Erase "buy milk"', vocabulary, wordnet)[0] == "delete"
    assert instruction_readings("Remove it from the list", vocabulary, wordnet)[0] == "Remove"  # known: itself
