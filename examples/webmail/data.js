// Word lists for the webmail demo: sender names, email topics, reply messages and goal phrasings.
// Loaded before app.js; everything here is plain data so the generator in app.js stays short.
"use strict";

// Two disjoint name lists: the train split is for training episodes, the test split holds names the agent
// has never seen. Names are single ASCII words and none contains another (so "Dan" never matches inside "Dana").
const TRAIN_NAMES = [
  "Alice", "Bob", "Carol", "Dan", "Eve", "Frank", "Grace", "Heidi", "Ivan", "Judy", "Mallory", "Oscar",
  "Peggy", "Trent", "Victor", "Walter", "Aisha", "Ahmed", "Akira", "Alejandro", "Amara", "Ananya", "Andrei",
  "Anika", "Arjun", "Astrid", "Ayumi", "Beatriz", "Bjorn", "Bongani", "Camila", "Chen", "Chiara", "Chidi",
  "Dario", "Deepa", "Diego", "Dmitri", "Ebony", "Elif", "Emeka", "Esther", "Fatima", "Felix", "Fiona",
  "Gabriel", "Gita", "Hana", "Hamid", "Hiroshi", "Hugo", "Ines", "Ingrid", "Isaac", "Jamal", "Javier", "Jin",
  "Joao", "Kai", "Kamala", "Kenji", "Kofi", "Laila", "Lars", "Leilani", "Linnea", "Liam", "Lucia", "Luis",
  "Mai", "Malik", "Mateo", "Maya", "Mei", "Mohammed", "Nadia", "Naveen", "Nia", "Nikolai", "Nora", "Olga",
  "Omar", "Priya", "Quentin", "Rafael", "Rahel", "Ravi", "Rosa", "Ruth", "Sakura", "Samir", "Sanjay", "Sara",
  "Sione", "Sofia", "Sunil", "Tamar", "Tariq", "Thabo", "Tomas", "Uma", "Valentina", "Wei", "Xavier", "Yara",
  "Yusuf", "Zainab", "Zoe", "Adele", "Bruno", "Carmen", "Elena", "Farah", "Gustavo", "Helga", "Imani", "Jorge",
  "Keiko", "Leon", "Marta", "Nils", "Paolo", "Rashid", "Selin", "Tove", "Vera", "Wanjiru", "Yosef", "Zuri",
  "Aditi", "Baraka", "Cyrus", "Dalia", "Emil", "Freya", "Goran", "Hassan", "Ilse", "Jasmine", "Kiran", "Lwazi",
  "Mira", "Nasser", "Odile", "Pavel", "Rhea", "Soren", "Teodor", "Ximena", "Yuki", "Zeynep", "Agnes", "Bilal",
  "Consuelo", "Dev", "Efua", "Fumiko", "Gwen", "Hiba", "Obinna", "Rustam"
];

const TEST_NAMES = [
  "Abena", "Bashir", "Cosmin", "Delphine", "Eun", "Folake", "Gideon", "Hyun", "Ibrahim", "Jadwiga", "Kwame",
  "Lucinda", "Magnus", "Nkechi", "Orla", "Pilar", "Quang", "Renata", "Shira", "Takumi", "Ulrich", "Vikram",
  "Wilhelmina", "Xochitl", "Yannick", "Zora", "Aurelio", "Birgit", "Chiamaka", "Darius", "Ekaterina", "Florin",
  "Gulnara", "Hemi", "Isolde", "Jovan", "Kalani", "Ludmila", "Mathias", "Noor"
];

// Names for the fixed inbox shown without ?seed (Alice is deliberately absent: she is the forward recipient
// in the default instruction "Forward Bob's message to Alice").
const DEFAULT_SENDERS = ["Bob", "Carol", "Dan", "Eve", "Grace"];

// Each topic gives one email: a subject line and the body text (the greeting and sign-off are added around it).
const TOPICS = [
  { subject: "Lunch on Friday?", text: "Are you free for lunch on Friday? I was thinking of the noodle place near the station." },
  { subject: "Quarterly report draft", text: "I attached the first draft of the quarterly report. Could you check the numbers in section two?" },
  { subject: "Team offsite", text: "We are planning the team offsite for next month. Please tell me which weekend works for you." },
  { subject: "Book recommendation", text: "I just finished a great mystery novel and thought of you. I can lend it to you next week." },
  { subject: "Flight details", text: "My flight lands at six in the evening on Tuesday. Could someone pick me up at the airport?" },
  { subject: "Running club", text: "The running club meets again on Saturday morning at the park entrance. New members are welcome." },
  { subject: "Invoice 2291", text: "The invoice for last month is ready. Payment is due by the end of the week." },
  { subject: "Garden party", text: "We are having a small garden party on Sunday afternoon. Bring a friend if you like." },
  { subject: "Project kickoff", text: "The kickoff meeting for the new project is on Monday at ten. I booked the large meeting room." },
  { subject: "Recipe you asked for", text: "Here is the lentil soup recipe. The secret is a little lemon juice right before serving." },
  { subject: "Moving boxes", text: "I have a stack of moving boxes I no longer need. Let me know if you want them." },
  { subject: "Concert tickets", text: "I got two extra tickets for the concert on Thursday. Would you like to come along?" },
  { subject: "Server maintenance", text: "The mail server will be down for maintenance tonight from midnight until two." },
  { subject: "Birthday surprise", text: "We are collecting money for a birthday gift for our manager. Please keep it a secret." },
  { subject: "Hiking trip photos", text: "I uploaded the photos from our hiking trip. The view from the summit came out really well." },
  { subject: "Library books due", text: "Your library books are due back on Wednesday. You can renew them once online." },
  { subject: "Design review", text: "The new homepage design is ready for review. I would love your feedback before Friday." },
  { subject: "Dentist appointment", text: "This is a reminder of your dentist appointment on Thursday at three in the afternoon." },
  { subject: "Weekend plans", text: "A few of us are going to the lake this weekend. There is room for one more in the car." },
  { subject: "New coffee machine", text: "The new coffee machine in the kitchen is finally working. Please clean the milk frother after use." },
  { subject: "Conference talk", text: "My talk at the conference was accepted. I would appreciate a practice audience next week." },
  { subject: "Apartment viewing", text: "The landlord can show us the apartment on Saturday at noon. Does that time suit you?" },
  { subject: "Volunteer shift", text: "Thank you for signing up to volunteer. Your shift at the food bank starts at nine." },
  { subject: "Bike repair", text: "Your bike is ready to collect from the shop. They replaced the chain and both brake pads." },
];

const GREETINGS = ["Hi,", "Hello,", "Hey there,", "Good morning,", "Hi again,"];
const SIGNOFFS = ["Thanks,", "Best,", "Cheers,", "See you soon,", "Kind regards,"];

// Reply messages for reply goals: plain words only, so a copy made from lower-cased goal tokens still matches.
const REPLY_MESSAGES = [
  "Sounds good to me", "See you then", "Thanks for letting me know", "I will be there", "Count me in",
  "Let me check and get back to you", "That works for me", "Sorry I cannot make it", "Great news",
  "Please send me the details", "I am on it", "Can we move it to next week", "Thank you so much",
  "Looks great", "Happy to help", "I will call you later",
];

// Natural-language phrasings per task; {by}, {to} and {message} are filled from the goal's fields.
const GOAL_TEMPLATES = {
  forward: [
    "Forward {by}'s message to {to}",
    "Send the email from {by} to {to}",
    "Forward the email from {by} to {to}",
    "Pass {by}'s email along to {to}",
    "{to} should see the message from {by}. Forward it",
  ],
  reply: [
    "Reply to {by} with \"{message}\"",
    "Answer {by}'s email with \"{message}\"",
    "Respond to the message from {by} saying \"{message}\"",
    "Write back to {by}: \"{message}\"",
  ],
  delete: [
    "Delete the email from {by}",
    "Remove {by}'s message",
    "Trash the message from {by}",
    "Get rid of {by}'s email",
  ],
  star: [
    "Star the email from {by}",
    "Star {by}'s message",
    "Mark the message from {by} with a star",
    "Put a star on {by}'s email",
  ],
};
